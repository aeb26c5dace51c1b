"""Zoom / crop policies for the stabilizing warp (SPEC 5.8): a fixed zoom, or an adaptive zoom that keeps the
output crop inside the source frame, smoothed over time.

**Zoom.** The output is a pinhole view ``K_out = output_K(camera, zoom, width, height)``: the source's focal
length (scaled to the output size) times ``zoom``, centred. ``zoom > 1`` crops in. Linear crop fraction
``1 / zoom`` (:func:`crop_fraction`): the SPEC 7 cropping score of a pure zoom about the centre.

**Per-frame requirement** (:func:`required_zoom`). For a candidate zoom, border samples of the output frame
(``samples_per_side`` evenly spaced on each side, corners included, at the pixel centres ``0 .. width - 1``,
``0 .. height - 1``) are mapped with :func:`fwstab.warp.core.output_to_source` (virtual orientation, real
per-row orientations, lens; the row orientation extrapolated beyond the sensor rows, as the warp grids do)
and must (a) land inside the source image ``[m, W - 1 - m] x [m, H - 1 - m]`` (``m = margin_px``, less
1e-6 px of rounding slack) and (b) come from a ray the lens can image: in front of a pinhole (``z > 0``, and
inside the radius where its radial distortion is still monotonic), within ``FisheyeCamera.theta_max`` of a
fisheye's axis. Zooming in shrinks the output's ray bundle (the rays at a larger zoom are a subset), so
feasibility is monotonic in the zoom and the smallest feasible zoom in ``[min_zoom, max_zoom]`` is found by
bisection, all frames at once, to ``tol``. The image of the output border encloses the image of the whole
output frame (the map is continuous and one-to-one), so the border decides. A pinhole maps straight edges to
straight edges: the corners decide. Through a fisheye a border edge bows out between two samples (a straight
output edge is a curve in the source): the overshoot falls quickly with ``samples_per_side`` (32, the
default, keeps it to a fraction of a pixel at 1080p) and ``margin_px`` absorbs the rest. ``iterations`` is
the row fixed-point count of the warp (use the warp's own). Frames infeasible even at ``max_zoom`` get
``max_zoom`` and are marked (:attr:`ZoomResult.infeasible`).

**Temporal smoothing** (:func:`smooth_zoom`), never below the requirement ``z``: with
``W = round(smoothing_s * fps)`` frames,

1. ``m_j = max(z_{j-W} .. z_{j+W})`` (a forward + backward running max, edges clipped to the clip): the zoom
   rises *before* it is needed and falls only after;
2. ``s_k = sum_{|i| <= W} h_i m_{k+i}`` with ``h`` a normalised Hann window of ``2W + 1`` taps (edges
   padded with the end values): a smooth (C1) curve.

Every ``m_{k+i}`` in the sum covers frame ``k`` (``|i| <= W``), so ``m_{k+i} >= z_k`` and the weighted mean
``s_k >= z_k`` exactly; a final ``max(s, z)`` only absorbs float rounding. ``smoothing_s = 0`` returns ``z``.
"""

from __future__ import annotations

import math
import warnings
from abc import ABC, abstractmethod
from typing import Any, NamedTuple

import numpy as np

from fwstab.errors import InputError
from fwstab.geometry import xp
from fwstab.geometry.camera import CameraModel, FisheyeCamera, PinholeCamera
from fwstab.geometry.quaternion import quat_normalize, quat_to_matrix
from fwstab.warp.core import OutputLens, interp_rows, output_K, output_rays, output_to_source
from fwstab.warp.zoom_bisect import bisect_step, running_extreme, undecisive

#: rounding slack (px) of the inside test: a border landing exactly on the source border is inside
_EPS_PX = 1e-6

#: fixed zoom matching the protrusion loss's crop window (SPEC 6: side ratio 0.85)
DEFAULT_FIXED_ZOOM = 1.0 / 0.85


def fixed_zoom(n: int, zoom: float = DEFAULT_FIXED_ZOOM) -> np.ndarray:
    """``(n,)`` constant zoom."""
    if not zoom > 0:
        raise ValueError(f"zoom must be > 0, got {zoom}")
    return np.full(int(n), float(zoom))


def crop_fraction(zoom: np.ndarray | float) -> np.ndarray:
    """Linear fraction of the source kept per frame, ``min(1, 1 / zoom)`` (SPEC 7 cropping of a centred
    zoom; the area fraction is its square)."""
    return np.minimum(1.0, 1.0 / np.asarray(zoom, dtype=np.float64))


def crop_report(zoom: np.ndarray) -> dict[str, float]:
    """Summary of a zoom curve: mean / min linear crop fraction, mean area fraction, mean / max zoom."""
    z = np.asarray(zoom, dtype=np.float64)
    c = crop_fraction(z)
    return {
        "crop_mean": float(c.mean()),
        "crop_min": float(c.min()),
        "crop_area_mean": float((c**2).mean()),
        "zoom_mean": float(z.mean()),
        "zoom_max": float(z.max()),
    }


def border_points(width: int, height: int, samples_per_side: int = 32) -> np.ndarray:
    """``(S, 2)`` float64 output pixels on the frame border: ``samples_per_side`` per side, corners once."""
    n = max(2, int(samples_per_side))
    xs = np.linspace(0.0, width - 1.0, n)
    ys = np.linspace(0.0, height - 1.0, n)
    top = np.stack([xs, np.zeros_like(xs)], -1)
    bottom = np.stack([xs, np.full_like(xs, height - 1.0)], -1)
    left = np.stack([np.zeros_like(ys[1:-1]), ys[1:-1]], -1)
    right = np.stack([np.full_like(ys[1:-1], width - 1.0), ys[1:-1]], -1)
    return np.concatenate([top, bottom, left, right], 0)


def _pinhole_r_max(dist: tuple[float, ...]) -> float:
    """Largest undistorted normalised radius where ``r (1 + k1 r² + k2 r⁴ + k3 r⁶)`` still increases."""
    k1, k2, _, _, k3 = dist
    r = np.linspace(0.0, 20.0, 200001)
    r2 = r * r
    d = 1 + 3 * k1 * r2 + 5 * k2 * r2**2 + 7 * k3 * r2**3
    bad = np.nonzero(d <= 0)[0]
    return math.inf if bad.size == 0 else float(r[max(bad[0] - 1, 0)])


def lens_valid(camera: CameraModel):
    """Predicate on camera-frame rays ``(..., 3)``: can the lens image them (see the module docstring)?"""
    if isinstance(camera, FisheyeCamera):
        th_max = camera.theta_max

        def ok(v: np.ndarray) -> np.ndarray:
            return np.arctan2(np.sqrt(np.sum(v[..., :2] ** 2, axis=-1)), v[..., 2]) < th_max - 1e-9

        return ok
    r_max = _pinhole_r_max(camera.dist) if isinstance(camera, PinholeCamera) else math.inf

    def ok_pinhole(v: np.ndarray) -> np.ndarray:
        z = v[..., 2]
        good = z > 1e-9
        if math.isfinite(r_max):
            good = good & (np.sqrt(np.sum(v[..., :2] ** 2, axis=-1)) < r_max * np.maximum(z, 1e-9))
        return good

    return ok_pinhole


def _matvec(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R v`` of matrices ``(..., 3, 3)`` and vectors ``(..., 3)`` element by element (no BLAS call)."""
    return np.stack(
        [R[..., i, 0] * v[..., 0] + R[..., i, 1] * v[..., 1] + R[..., i, 2] * v[..., 2] for i in range(3)], -1
    )


def _as_f64(x: Any) -> np.ndarray:
    return np.asarray(xp.to_numpy(x), dtype=np.float64)


def crop_inside(
    camera: CameraModel,
    zoom: np.ndarray,
    q_virtual: np.ndarray,
    q_rows: np.ndarray,
    *,
    width: int,
    height: int,
    points: np.ndarray,
    margin_px: float = 0.0,
    iterations: int = 3,
    valid=None,
    lens: OutputLens | None = None,
) -> np.ndarray:
    """``(N,)`` bool: every output ``points (S, 2)`` of each frame maps inside the source and the lens
    (``lens``: the output projection, None = rectilinear). Arrays (or tensors), computed in numpy."""
    zoom, q_virtual, q_rows, points = (_as_f64(a) for a in (zoom, q_virtual, q_rows, points))
    n = q_virtual.shape[0]
    K = output_K(camera, zoom, width, height)  # (N, 3, 3)
    p_out = np.broadcast_to(points[None], (n, *points.shape))
    p = output_to_source(points, K, q_virtual, q_rows, camera, iterations, extrapolate_rows=True, lens=lens)
    W, H, m = camera.width, camera.height, float(margin_px) - _EPS_PX
    inside = (p[..., 0] >= m) & (p[..., 0] <= W - 1 - m) & (p[..., 1] >= m) & (p[..., 1] <= H - 1 - m)
    inside = inside & np.isfinite(p).all(-1)
    # the ray in the real camera at the row it lands on (the last fixed-point row)
    d = _matvec(quat_to_matrix(q_virtual)[..., None, :, :], output_rays(p_out, K, lens))
    Rr = quat_to_matrix(interp_rows(q_rows, np.nan_to_num(p[..., 1]), camera.height))
    v = _matvec(np.swapaxes(Rr, -1, -2), d)
    ok = (valid or lens_valid(camera))(v)
    return (inside & ok).all(-1)


def required_zoom(
    camera: CameraModel,
    q_virtual: Any,
    q_rows: Any,
    *,
    width: int | None = None,
    height: int | None = None,
    min_zoom: float = 1.0,
    max_zoom: float = 3.0,
    samples_per_side: int = 32,
    margin_px: float = 0.0,
    tol: float = 1e-4,
    iterations: int = 3,
    chunk: int = 2048,
    decisive_window: int | None = None,
    lens: OutputLens | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Smallest zoom per frame in ``[min_zoom, max_zoom]`` keeping the crop inside the source (bisection to
    ``tol``), and ``(N,)`` bool of the frames infeasible even at ``max_zoom`` (given ``max_zoom``).

    ``q_virtual (N, 4)``, ``q_rows (N, R, 4)`` (rows spread evenly top to bottom, :mod:`fwstab.warp.core`);
    output ``width x height`` (default the source size), its projection ``lens`` (None: rectilinear). Frames
    are evaluated ``chunk`` at a time.

    ``decisive_window = W``: only what a running max over ``±W`` frames (:func:`smooth_zoom`) can see is
    bisected to the end. After each step, a frame whose bracket's upper end ``hi_i`` is at most
    ``min_{|j - i| <= W} max_{|k - j| <= W} lo_k`` (the certain window maxima; ``lo`` is infeasible, so every
    requirement ``r_k > lo_k``, and a settled frame's bound is its value) can no longer be the maximum of any
    window holding it: it stops there and returns ``hi_i`` (feasible, ``>=`` its requirement, ``<=`` every
    such window's maximum). The others are bisected through the same steps as without it, so their values,
    every ``±W`` running max and hence the smoothed zoom are identical, at a fraction of the evaluations."""
    if not 0 < min_zoom <= max_zoom:
        raise ValueError(f"need 0 < min_zoom <= max_zoom, got {min_zoom}, {max_zoom}")
    w = camera.width if width is None else int(width)
    h = camera.height if height is None else int(height)
    qv = quat_normalize(_as_f64(q_virtual))
    qr = quat_normalize(_as_f64(q_rows))
    if qv.ndim != 2 or qr.ndim != 3 or qr.shape[0] != qv.shape[0]:
        raise ValueError(f"q_virtual must be (N, 4) and q_rows (N, R, 4), got {tuple(qv.shape)}, {tuple(qr.shape)}")
    pts = border_points(w, h, samples_per_side)
    valid = lens_valid(camera)
    steps = max(1, math.ceil(math.log2(max((max_zoom - min_zoom) / tol, 1.0))))
    n = qv.shape[0]

    def feasible(z: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
        """Feasibility of zoom ``z`` for the frames ``idx`` (None: all), ``chunk`` frames at a time."""
        sel = np.arange(n) if idx is None else idx
        out = []
        for s in range(0, sel.shape[0], chunk):
            k = sel[s : s + chunk]
            out.append(
                crop_inside(
                    camera,
                    z[s : s + chunk],
                    qv[k],
                    qr[k],
                    width=w,
                    height=h,
                    points=pts,
                    margin_px=margin_px,
                    iterations=iterations,
                    valid=valid,
                    lens=lens,
                )
            )
        return np.concatenate(out) if out else np.zeros(0, dtype=bool)

    lo = np.full(n, float(min_zoom))
    hi = np.full(n, float(max_zoom))
    ok_lo = feasible(lo)
    bad = ~feasible(hi)
    settled = ok_lo | bad
    value = np.where(ok_lo & ~bad, lo, hi)  # the settled frames' values
    active = ~settled if max_zoom > min_zoom else np.zeros(n, dtype=bool)
    W = None if decisive_window is None or int(decisive_window) <= 0 else int(decisive_window)
    for _ in range(steps if max_zoom > min_zoom else 0):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        bisect_step(lo, hi, idx, feasible)
        if W is not None:
            active &= ~undecisive(settled, value, lo, hi, W)
    return np.where(settled, value, hi), bad


def smoothing_window(fps: float | None, smoothing_s: float) -> int:
    """``W = round(smoothing_s * fps)`` frames (0 when not smoothing)."""
    if not smoothing_s > 0 or fps is None or not fps > 0:
        return 0
    return int(round(float(smoothing_s) * float(fps)))


def smooth_zoom(required: np.ndarray, fps: float, smoothing_s: float = 1.0) -> np.ndarray:
    """Running max over ``±W`` frames then a ``2W + 1``-tap Hann mean (``W = round(smoothing_s * fps)``);
    never below ``required`` (proof in the module docstring)."""
    z = np.asarray(required, dtype=np.float64)
    W = smoothing_window(fps, smoothing_s)
    if W <= 0 or len(z) < 2:
        return z.copy()
    m = running_extreme(z, W, np.max)
    h = np.hanning(2 * W + 3)[1:-1]
    s = np.convolve(np.pad(m, W, mode="edge"), h / h.sum(), mode="valid")  # h is symmetric
    return np.maximum(s, z)


def adaptive_zoom(
    camera: CameraModel,
    q_virtual: Any,
    q_rows: Any,
    *,
    width: int | None = None,
    height: int | None = None,
    min_zoom: float = 1.0,
    max_zoom: float = 3.0,
    smoothing_s: float = 1.0,
    fps: float | None = None,
    samples_per_side: int = 32,
    margin_px: float = 0.0,
    tol: float = 1e-4,
    iterations: int = 3,
    return_required: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """``(N,)`` zoom per frame keeping the crop inside the source, smoothed over ``smoothing_s`` seconds at
    ``fps`` and never below the per-frame requirement (module docstring); with ``return_required`` also the
    per-frame requirement. Frames infeasible at ``max_zoom`` are warned about once."""
    policy = AdaptiveZoom(
        min_zoom=min_zoom,
        max_zoom=max_zoom,
        smoothing_s=smoothing_s,
        samples_per_side=samples_per_side,
        margin_px=margin_px,
        tol=tol,
        iterations=iterations,
    )
    z, req, bad = policy.solve(camera, q_virtual, q_rows, width, height, fps, exact_required=return_required)
    if bad.any():
        warnings.warn(
            f"adaptive zoom: {int(bad.sum())} of {len(bad)} frames need more than max_zoom={max_zoom} "
            "(their crop shows borders); raise max_zoom or smooth less",
            stacklevel=2,
        )
    return (z, req) if return_required else z


class ZoomResult(NamedTuple):
    """A zoom policy's answer for a path of ``N`` frames: ``zoom (N,)``; ``required (N,)`` the per-frame
    requirement it was smoothed from (None for a fixed zoom; with smoothing exact where a ``±W`` running max can
    see it, else an upper bound that no window's max reaches: :func:`required_zoom`'s ``decisive_window``);
    ``infeasible (N,)`` bool, the frames whose crop could not be kept inside the source (borders show)."""

    zoom: np.ndarray
    required: np.ndarray | None
    infeasible: np.ndarray

    @property
    def infeasible_frames(self) -> np.ndarray:
        """The indices (into the path given) of the infeasible frames, ``int64``."""
        return np.flatnonzero(self.infeasible).astype(np.int64)


class ZoomPolicy(ABC):
    """A zoom per output frame for a virtual path (``conf/warp/zoom/``): called with the camera, the virtual
    path ``(N, 4)``, the real per-row orientations ``(N, R, 4)``, the output size and the frame rate, it
    returns a :class:`ZoomResult` (``lens``: the output projection, :class:`~fwstab.warp.core.OutputLens`;
    None = rectilinear). A policy keeps no state between calls."""

    @abstractmethod
    def __call__(
        self,
        camera: CameraModel,
        q_virtual: Any,
        q_rows: Any = None,
        width: int | None = None,
        height: int | None = None,
        fps: float | None = None,
        *,
        lens: OutputLens | None = None,
    ) -> ZoomResult: ...


class FixedZoom(ZoomPolicy):
    """Config target (``conf/warp/zoom/fixed.yaml``): the same zoom for every frame (never infeasible: the
    borders it shows are the user's choice)."""

    def __init__(self, zoom: float = DEFAULT_FIXED_ZOOM) -> None:
        fixed_zoom(1, zoom)  # validates
        self.zoom = float(zoom)

    def __call__(self, camera: CameraModel, q_virtual: Any, *_: Any, **__: Any) -> ZoomResult:
        n = len(q_virtual)
        return ZoomResult(fixed_zoom(n, self.zoom), None, np.zeros(n, dtype=bool))

    def __repr__(self) -> str:
        return f"FixedZoom(zoom={self.zoom})"


_INTEGER_OPTIONS = ("samples_per_side", "iterations", "limit_iterations")


def _check_number(name: str, v: Any, integer: bool) -> None:
    """One error line for a ``warp.zoom`` option that is not a finite number (an integer where counted)."""
    ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
    if not ok or (integer and float(v) != int(v)):
        raise InputError(None, f"warp.zoom.{name} must be {'an integer' if integer else 'a number'}, got {v!r}")


class AdaptiveZoom(ZoomPolicy):
    """Config target (``conf/warp/zoom/adaptive.yaml``): :func:`adaptive_zoom` with stored parameters; a call
    returns the :class:`ZoomResult` (the infeasible frames are those that needed more than ``max_zoom``).
    ``limit_iterations``: how often a smoother that can is re-run with less smoothing where frames need more
    than ``max_zoom`` (:mod:`fwstab.stabilize.zoom_limit`)."""

    def __init__(
        self,
        *,
        min_zoom: float = 1.0,
        max_zoom: float = 3.0,
        smoothing_s: float = 1.0,
        samples_per_side: int = 32,
        margin_px: float = 0.0,
        tol: float = 1e-4,
        iterations: int = 3,
        limit_iterations: int = 30,
    ) -> None:
        given = dict(locals())
        for k in ("min_zoom", "max_zoom", "smoothing_s", "margin_px", "tol", *_INTEGER_OPTIONS):
            _check_number(k, given[k], k in _INTEGER_OPTIONS)
        if not 0 < min_zoom <= max_zoom:
            raise InputError(
                None, f"warp.zoom: need 0 < min_zoom <= max_zoom, got min_zoom={min_zoom}, max_zoom={max_zoom}"
            )
        self.min_zoom, self.max_zoom = float(min_zoom), float(max_zoom)
        self.smoothing_s, self.margin_px, self.tol = float(smoothing_s), float(margin_px), float(tol)
        self.samples_per_side, self.iterations = int(samples_per_side), int(iterations)
        if not 0 <= limit_iterations <= 30:
            raise InputError(None, f"warp.zoom.limit_iterations must be in 0..30, got {limit_iterations}")
        self.limit_iterations = int(limit_iterations)  # fwstab.stabilize.zoom_limit's re-plans

    def __call__(self, camera: CameraModel, q_virtual: Any, q_rows: Any, *args: Any, **kw: Any) -> ZoomResult:
        """:meth:`solve` (the same arguments)."""
        return self.solve(camera, q_virtual, q_rows, *args, **kw)

    def solve(
        self,
        camera: CameraModel,
        q_virtual: Any,
        q_rows: Any,
        width: int | None = None,
        height: int | None = None,
        fps: float | None = None,
        *,
        lens: OutputLens | None = None,
        exact_required: bool = False,
    ) -> ZoomResult:
        """The :class:`ZoomResult` ``(zoom, required, infeasible)``; ``exact_required``: every frame's
        requirement bisected to the end (else only where a ``±W`` running max can see it, :func:`required_zoom`'s
        ``decisive_window``: the zoom is the same)."""
        if self.smoothing_s > 0 and (fps is None or not fps > 0):
            raise ValueError("adaptive zoom: fps is required when smoothing_s > 0")
        req, bad = required_zoom(
            camera,
            q_virtual,
            q_rows,
            width=width,
            height=height,
            min_zoom=self.min_zoom,
            max_zoom=self.max_zoom,
            samples_per_side=self.samples_per_side,
            margin_px=self.margin_px,
            tol=self.tol,
            iterations=self.iterations,
            decisive_window=None if exact_required else smoothing_window(fps, self.smoothing_s),
            lens=lens,
        )
        return ZoomResult(smooth_zoom(req, fps or 1.0, self.smoothing_s), req, np.asarray(bad, dtype=bool))

    def __repr__(self) -> str:
        return (
            f"AdaptiveZoom(min_zoom={self.min_zoom}, max_zoom={self.max_zoom}, "
            f"smoothing_s={self.smoothing_s}, samples_per_side={self.samples_per_side}, "
            f"margin_px={self.margin_px}, limit_iterations={self.limit_iterations})"
        )

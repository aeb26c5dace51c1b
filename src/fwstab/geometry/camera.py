"""Camera models: pinhole (OpenCV radial-tangential distortion) and OpenCV fisheye (Kannala-Brandt).

Conventions:

- camera frame x right, y down, z forward (OpenCV); pixel coordinates ``(u, v)`` with the centre of the
  top-left pixel at ``(0, 0)`` (OpenCV's convention, what ``cv2.remap`` expects);
- ``project`` takes points or ray directions ``(..., 3)`` in the camera frame and returns pixels
  ``(..., 2)``; ``unproject`` takes pixels and returns unit rays ``(..., 3)``;
- both take numpy arrays or torch tensors and return the same kind (one implementation,
  :mod:`fwstab.geometry.xp`), broadcast over leading dims and are differentiable on tensors; use float64 where
  accuracy matters (round trips are exact to ~1e-9 px in float64, ~1e-3 px in float32);
- intrinsics are for the stated ``width x height``; :meth:`CameraModel.scaled` gives the same lens at another
  resolution (intrinsics scale with the image, distortion coefficients are unit-free and unchanged).

The fisheye model is OpenCV's ``cv2.fisheye``: with ``θ`` the angle of the ray from the optical axis,
``θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)`` and the distorted normalized point is ``θ_d`` along the
ray's azimuth. Rays beyond 90° from the axis are valid (``θ = atan2(r, z)``) as long as ``θ_d(θ)`` is
increasing; :attr:`FisheyeCamera.theta_max` is where it stops increasing (or pi).
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from fwstab.geometry import xp

if TYPE_CHECKING:
    import torch

Tensor = Any  # a numpy array or a torch tensor


@dataclass(frozen=True)
class CameraModel(ABC):
    """Intrinsics shared by every lens model (pixels, for an image of ``width x height``)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    kind: str = field(init=False, default="")

    @property
    def K(self) -> np.ndarray:
        """3x3 camera matrix (float64)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def K_tensor(self, dtype: torch.dtype | None = None) -> torch.Tensor:
        import torch

        return torch.tensor(self.K, dtype=torch.float64 if dtype is None else dtype)

    def scaled(self, width: int, height: int) -> CameraModel:
        """The same lens imaging onto ``width x height`` pixels (pixel-centre-aware scaling)."""
        sx, sy = width / self.width, height / self.height
        return replace(
            self,
            width=int(width),
            height=int(height),
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
        )

    def zoomed(self, zoom: float) -> CameraModel:
        """Focal length multiplied by ``zoom`` (> 1 crops in), centre unchanged."""
        return replace(self, fx=self.fx * zoom, fy=self.fy * zoom)

    def pixel_grid(self, step: int = 1, dtype: Any = None) -> Tensor:
        """Pixel coordinates ``(Hs, Ws, 2)`` of every ``step``-th pixel, the last row/column included: a tensor
        (default float32), or a numpy array when ``dtype`` is a numpy dtype."""
        if dtype is not None and not xp.is_torch_dtype(dtype):
            xs, ys = (_grid_axis_np(n, step).astype(dtype) for n in (self.width, self.height))
            gx, gy = np.meshgrid(xs, ys)
            return np.stack([gx, gy], axis=-1)
        import torch

        dtype = torch.float32 if dtype is None else dtype
        xs = _grid_axis(self.width, step, dtype)
        ys = _grid_axis(self.height, step, dtype)
        gy, gx = torch.meshgrid(ys, xs, indexing="ij")
        return torch.stack([gx, gy], dim=-1)

    def _to_normalized(self, pixels: Tensor) -> tuple[Tensor, Tensor]:
        return (pixels[..., 0] - self.cx) / self.fx, (pixels[..., 1] - self.cy) / self.fy

    def _from_normalized(self, x: Tensor, y: Tensor) -> Tensor:
        return xp.stack([self.fx * x + self.cx, self.fy * y + self.cy], axis=-1)

    @abstractmethod
    def project(self, points: Tensor) -> Tensor:
        """Pixels ``(..., 2)`` of camera-frame points or directions ``(..., 3)``."""

    @abstractmethod
    def unproject(self, pixels: Tensor) -> Tensor:
        """Unit rays ``(..., 3)`` (camera frame) through pixels ``(..., 2)``."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """Plain dict for ``meta.yaml`` (inverse of :func:`camera_from_dict`)."""

    def _base_dict(self) -> dict[str, Any]:
        return {
            "model": self.kind,
            "width": int(self.width),
            "height": int(self.height),
            "fx": float(self.fx),
            "fy": float(self.fy),
            "cx": float(self.cx),
            "cy": float(self.cy),
        }


def _grid_axis_np(n: int, step: int) -> np.ndarray:
    ax = np.arange(0, n, step, dtype=np.float64)
    return ax if ax[-1] == n - 1 else np.append(ax, float(n - 1))


def _grid_axis(n: int, step: int, dtype: torch.dtype) -> torch.Tensor:
    import torch

    ax = torch.arange(0, n, step, dtype=dtype)
    if ax[-1] != n - 1:
        ax = torch.cat([ax, torch.tensor([n - 1], dtype=dtype)])
    return ax


@dataclass(frozen=True)
class PinholeCamera(CameraModel):
    """Pinhole camera with OpenCV's ``(k1, k2, p1, p2, k3)`` distortion (all zero by default)."""

    dist: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    kind: str = field(init=False, default="pinhole")

    def __post_init__(self) -> None:
        d = tuple(float(v) for v in self.dist) + (0.0,) * (5 - len(self.dist))
        if len(d) != 5:
            raise ValueError(f"pinhole distortion takes up to 5 coefficients (k1, k2, p1, p2, k3), got {d}")
        object.__setattr__(self, "dist", d)

    @property
    def has_distortion(self) -> bool:
        return any(v != 0.0 for v in self.dist)

    def _distort(self, x: Tensor, y: Tensor) -> tuple[Tensor, Tensor]:
        k1, k2, p1, p2, k3 = self.dist
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return xd, yd

    def project(self, points: Tensor) -> Tensor:
        z = points[..., 2]
        x, y = points[..., 0] / z, points[..., 1] / z
        if self.has_distortion:
            x, y = self._distort(x, y)
        return self._from_normalized(x, y)

    def unproject(self, pixels: Tensor) -> Tensor:
        xd, yd = self._to_normalized(pixels)
        x, y = xd, yd
        if self.has_distortion:
            # Gauss-Newton on the 2x2 distortion map (converges in a few steps inside the image).
            for _ in range(20):
                fx_, fy_ = self._distort(x, y)
                ex, ey = fx_ - xd, fy_ - yd
                h = 1e-6
                ax_, ay_ = self._distort(x + h, y)
                bx_, by_ = self._distort(x, y + h)
                j11, j21 = (ax_ - fx_) / h, (ay_ - fy_) / h
                j12, j22 = (bx_ - fx_) / h, (by_ - fy_) / h
                det = j11 * j22 - j12 * j21
                x = x - (j22 * ex - j12 * ey) / det
                y = y - (-j21 * ex + j11 * ey) / det
        ray = xp.stack([x, y, xp.namespace(x).ones_like(x)], axis=-1)
        return ray / xp.norm(ray, axis=-1, keepdims=True)

    def to_dict(self) -> dict[str, Any]:
        return {**self._base_dict(), "dist": [float(v) for v in self.dist]}


@dataclass(frozen=True)
class FisheyeCamera(CameraModel):
    """OpenCV fisheye (Kannala-Brandt) camera with ``(k1, k2, k3, k4)``."""

    dist: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    kind: str = field(init=False, default="fisheye")

    def __post_init__(self) -> None:
        d = tuple(float(v) for v in self.dist)
        if len(d) != 4:
            raise ValueError(f"fisheye distortion takes 4 coefficients (k1..k4), got {d}")
        object.__setattr__(self, "dist", d)

    def _theta_d(self, theta: Tensor) -> Tensor:
        k1, k2, k3, k4 = self.dist
        t2 = theta * theta
        return theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))

    def _dtheta_d(self, theta: Tensor) -> Tensor:
        k1, k2, k3, k4 = self.dist
        t2 = theta * theta
        return 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))

    @property
    def theta_max(self) -> float:
        """Largest ray angle (rad) where the distortion polynomial is still increasing (at most pi)."""
        return _theta_max(self.dist)

    def project(self, points: Tensor) -> Tensor:
        x, y, z = points[..., 0], points[..., 1], points[..., 2]
        ns = xp.namespace(points)
        r2 = x * x + y * y
        tiny = r2 < 1e-24
        r = ns.sqrt(ns.where(tiny, ns.ones_like(r2), r2))
        theta = ns.atan2(r, z)
        # theta_d / r, with its limit 1 / z on the axis
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = ns.where(tiny, 1.0 / z, self._theta_d(theta) / r)
        return self._from_normalized(x * scale, y * scale)

    def unproject(self, pixels: Tensor) -> Tensor:
        xd, yd = self._to_normalized(pixels)
        ns = xp.namespace(xd)
        rd2 = xd * xd + yd * yd
        tiny = rd2 < 1e-24
        rd = ns.sqrt(ns.where(tiny, ns.ones_like(rd2), rd2))
        th_max = self.theta_max
        theta = xp.clip(rd, hi=th_max)
        for _ in range(12):  # Newton on theta_d(theta) = rd
            theta = xp.clip(theta - (self._theta_d(theta) - rd) / self._dtheta_d(theta), 0.0, th_max)
        s = ns.where(tiny, ns.ones_like(rd), ns.sin(theta) / rd)
        c = ns.where(tiny, ns.ones_like(rd), ns.cos(theta))
        ray = xp.stack([xd * s, yd * s, c], axis=-1)
        return ray / xp.norm(ray, axis=-1, keepdims=True)

    def to_dict(self) -> dict[str, Any]:
        return {**self._base_dict(), "dist": [float(v) for v in self.dist]}


@functools.lru_cache(maxsize=64)
def _theta_max(dist: tuple[float, float, float, float]) -> float:
    """:attr:`FisheyeCamera.theta_max` of the coefficients ``dist``: the last of 20001 angles evenly spaced on
    ``[0, pi]`` before the polynomial's derivative first turns non-positive (pi when it never does)."""
    th = np.linspace(0.0, math.pi, 20001)
    k1, k2, k3, k4 = dist
    t2 = th * th
    bad = np.flatnonzero(1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4))) <= 0)
    return math.pi if bad.size == 0 else float(th[bad[0] - 1])


#: SPEC 4: the Walksnail Avatar Pro 1080p 16:9 wide profile (OpenCV fisheye), frame readout 10.01 ms.
WALKSNAIL_AVATAR_PRO = FisheyeCamera(
    width=1920, height=1080, fx=940.0, fy=940.0, cx=913.0, cy=562.0, dist=(-0.044, 0.022, -0.026, 0.008)
)
WALKSNAIL_READOUT_S = 0.01001

_MODELS: dict[str, type[CameraModel]] = {"pinhole": PinholeCamera, "fisheye": FisheyeCamera}


def camera_from_dict(d: dict[str, Any]) -> CameraModel:
    """Camera from a ``meta.yaml``-style dict: ``model`` (pinhole | fisheye), ``width``, ``height``,
    ``fx``, ``fy``, ``cx``, ``cy``, optional ``dist``; or ``K`` (3x3) in place of fx..cy.

    Raises ``ValueError`` with the offending key (also for intrinsics no lens has, :func:`implausibility`);
    callers wrap it into an :class:`InputError` naming the file.
    """
    d = dict(d)
    model = str(d.pop("model", "pinhole")).lower()
    if model in ("opencv_fisheye", "kannala_brandt"):
        model = "fisheye"
    if model not in _MODELS:
        raise ValueError(f"unknown camera model {model!r} (known: {', '.join(sorted(_MODELS))})")
    if "K" in d:
        try:
            K = np.asarray(d.pop("K"), dtype=float)
        except (TypeError, ValueError):
            raise ValueError("K must be a 3x3 matrix of numbers") from None
        if K.shape != (3, 3):
            raise ValueError(f"K must be a 3x3 matrix, got shape {K.shape}")
        d.update(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2])
    allowed = {"width", "height", "fx", "fy", "cx", "cy", "dist"}
    unknown = set(d) - allowed
    if unknown:
        known = sorted(allowed | {"model", "K"})
        raise ValueError(f"unknown camera keys {sorted(unknown)} (allowed: {known})")
    missing = {"width", "height", "fx", "fy", "cx", "cy"} - set(d)
    if missing:
        raise ValueError(f"camera is missing {sorted(missing)}")
    kwargs: dict[str, Any] = {k: float(d[k]) for k in ("fx", "fy", "cx", "cy")}
    kwargs.update(width=int(d["width"]), height=int(d["height"]))
    if not all(math.isfinite(v) for v in kwargs.values()):
        raise ValueError("camera intrinsics must be finite numbers")
    if kwargs["width"] <= 0 or kwargs["height"] <= 0 or kwargs["width"] > 32768 or kwargs["height"] > 32768:
        raise ValueError(f"camera size {kwargs['width']}x{kwargs['height']} is not a plausible image size")
    if not (kwargs["fx"] > 0 and kwargs["fy"] > 0):
        raise ValueError(f"focal lengths fx, fy must be positive, got {kwargs['fx']:g}, {kwargs['fy']:g}")
    if d.get("dist") is not None:
        kwargs["dist"] = tuple(float(v) for v in d["dist"])
        if not all(math.isfinite(v) for v in kwargs["dist"]):
            raise ValueError("distortion coefficients must be finite numbers")
    cam = _MODELS[model](**kwargs)
    problem = implausibility(cam)
    if problem is not None:
        raise ValueError(problem)
    return cam


# ------------------------------------------------------------------------------------------- plausibility
# Bounds for a lens wherever one enters (a Gyroflow lens profile, an inline ``lens={...}``, a ``meta.yaml``
# camera), taken from the spread of the whole Gyroflow lens-profile database (gyroflow/lens_profiles@886fc616,
# the 9,580 OpenCV-fisheye profiles fwstab parses) with a margin, so that real calibrations pass and numbers
# no lens has are refused:
#
# - fx, fy span 0.065 .. 139 x the image width (a 3.5 mm fisheye on a GH4 .. a 300 mm lens on a RED);
#   fx / fy spans 0.18 .. 1.67 (anamorphic lenses and a few poor calibrations);
# - the principal point lies inside the frame for 9,506 profiles; 61 put it more than 10 % of the frame outside
#   (up to 190 %), all of them long-lens calibrations where it is barely observable (Gyroflow itself ignores the
#   calibrated point of such profiles): those are refused, and left out of the shipped index;
# - the raw distortion coefficients span |k1| <= 247, |k2| <= 2.5e6, |k3| <= 1.5e10, |k4| <= 2.5e13 (long
#   lenses, whose small field leaves the high orders unconstrained), so a bound on the coefficients themselves
#   would refuse real profiles or nothing. What matters is their effect inside the image: each term of
#   theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8), relative to 1, at the ray angle of the farthest image
#   corner, stays below 4.8 over the database (median 0.15), and the polynomial reaches at least 1 / 2.13 of
#   the corner's distorted radius before it stops increasing (542 profiles fold a little before the corner).
FOCAL_RANGE = (0.03, 300.0)  # fx, fy as multiples of the image width
FOCAL_RATIO_RANGE = (0.1, 10.0)  # fx / fy
PRINCIPAL_MARGIN = 0.1  # cx, cy within the frame widened by this share of its width / height
DISTORTION_TERM_MAX = 10.0  # each distortion term at the farthest corner, relative to the undistorted radius
DISTORTION_REACH_MIN = 0.2  # the polynomial's largest radius before it folds, relative to the corner's radius


def _corner_radius(cam: CameraModel) -> float:
    """The distorted normalized radius of the image corner farthest from the principal point."""
    xs = ((-0.5 - cam.cx) / cam.fx, (cam.width - 0.5 - cam.cx) / cam.fx)
    ys = ((-0.5 - cam.cy) / cam.fy, (cam.height - 0.5 - cam.cy) / cam.fy)
    return max(math.hypot(x, y) for x in xs for y in ys)


def _fisheye_reach(dist: tuple[float, ...], r_c: float) -> tuple[float, float]:
    """``(largest theta_d before the polynomial stops increasing, the ray angle that reaches min(r_c, it))``."""
    k1, k2, k3, k4 = dist
    th = np.linspace(0.0, math.pi, 20001)
    t2 = th * th
    with np.errstate(all="ignore"):
        dtd = 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
        td = th * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
    bad = np.flatnonzero(~(dtd > 0) | ~np.isfinite(td))
    n = len(th) if bad.size == 0 else int(bad[0])
    if n < 2:
        return 0.0, 0.0
    reach = float(td[n - 1])
    return reach, float(np.interp(min(r_c, reach), td[:n], th[:n]))


def implausibility(cam: CameraModel) -> str | None:
    """What makes ``cam`` no real lens (one line naming the key and its value), or None when its intrinsics
    and distortion are within the ranges above."""
    w, h = cam.width, cam.height
    lo, hi = FOCAL_RANGE
    for key, f in (("fx", cam.fx), ("fy", cam.fy)):
        if not (math.isfinite(f) and lo * w <= f <= hi * w):
            return f"{key}={f:g} is {f / w:.3g} x the image width {w} (a lens has {lo:g}..{hi:g} x)"
    lo, hi = FOCAL_RATIO_RANGE
    if not lo <= cam.fx / cam.fy <= hi:
        return f"fx / fy = {cam.fx:g} / {cam.fy:g} = {cam.fx / cam.fy:.3g} (a lens has {lo:g}..{hi:g})"
    m = PRINCIPAL_MARGIN
    for key, c, n in (("cx", cam.cx, w), ("cy", cam.cy, h)):
        if not (math.isfinite(c) and -m * n <= c + 0.5 <= (1 + m) * n):
            return (
                f"principal point {key}={c:g} lies outside the {w}x{h} frame (at {(c + 0.5) / n:.3g} of its "
                f"{'width' if key == 'cx' else 'height'}; a lens has it inside, {m:.0%} margin)"
            )
    dist = tuple(getattr(cam, "dist", ()))
    if not all(math.isfinite(v) for v in dist):
        return f"distortion coefficients {list(dist)} are not finite"
    if not any(dist):
        return None
    r_c = _corner_radius(cam)
    if isinstance(cam, FisheyeCamera):
        reach, theta = _fisheye_reach(cam.dist, r_c)
        if reach < DISTORTION_REACH_MIN * r_c:
            return (
                f"distortion coefficients {list(dist)} fold the image: theta_d stops increasing at radius "
                f"{reach:.3g}, short of the corner's {r_c:.3g}"
            )
        terms = [(f"k{i + 1}", k, abs(k) * theta ** (2 * i + 2)) for i, k in enumerate(dist)]
    else:
        k1, k2, p1, p2, k3 = dist
        r = r_c
        terms = [
            ("k1", k1, abs(k1) * r**2),
            ("k2", k2, abs(k2) * r**4),
            ("p1", p1, 2 * abs(p1) * r),
            ("p2", p2, 2 * abs(p2) * r),
            ("k3", k3, abs(k3) * r**6),
        ]
    key, k, size = max(terms, key=lambda t: t[2])
    if not size < DISTORTION_TERM_MAX:
        return (
            f"distortion coefficient {key}={k:g}: its term is {size:.3g} x the undistorted radius at the image "
            f"corner (a lens stays below {DISTORTION_TERM_MAX:g} x)"
        )
    return None


#: a readout longer than the frame period by more than this share is no measurement error (the database's
#: plausible readouts exceed 1 / fps by up to 4.4 %, e.g. 8.7 ms at 4K 120 fps; 13 of its profiles state
#: 1.1 .. 6 frame periods, typing slips: the shipped index keeps those profiles without their readout)
READOUT_SLACK = 0.05
#: the longest readout without a frame rate to compare with (no video camera reads a frame out slower)
READOUT_MAX_S = 1.0


def readout_problem(readout: float, fps: float | None = None) -> str | None:
    """What is wrong with a rolling-shutter frame ``readout`` (s) at ``fps`` (None: unknown), as a phrase to
    follow the value (``f"readout {r} s {problem}"``), or None: it must be finite, >= 0 and at most one frame
    period (:data:`READOUT_SLACK`; :data:`READOUT_MAX_S` without a frame rate)."""
    if not math.isfinite(readout):
        return "is not a finite number"
    if readout < 0:
        return "is negative (0 = global shutter)"
    if fps is not None and math.isfinite(fps) and fps > 0:
        if readout > (1.0 + READOUT_SLACK) / fps:
            return f"is longer than a frame ({1e3 / fps:.2f} ms at {fps:g} fps)"
    elif readout > READOUT_MAX_S:
        return f"is longer than any camera's ({READOUT_MAX_S:g} s)"
    return None

"""Coarse warp grids: per frame, the source pixels of the output's coarse-grid nodes, backend-neutral.

A warp backend (:mod:`fwstab.warp.backends`) turns a :class:`CoarseGrid` into pixels: OpenCV upsamples it to
dense ``cv2.remap`` maps, the native kernel interpolates it on the fly. :func:`iter_grids` streams the grids
of a clip, a batch of frames per numpy program. Geometry: :func:`fwstab.warp.core.output_to_source`.

- Nodes: output pixel ``(x_j, y_i) = (j * step - 0.5, i * step - 0.5)``, ``j = 0 .. ceil((W - 0.5) / step)``
  (pixel centres as OpenCV: the top-left pixel's centre is ``(0, 0)``). The grid covers the whole image (last
  row and column included) and sits exactly where ``cv2.resize(INTER_LINEAR)`` by the integer factor
  ``step`` puts its samples once the result is cropped by ``step / 2``, so the dense map is exact bilinear
  interpolation of the grid (no edge clamping). ``step`` is a multiple of 4 (the 4:2:0 chroma grid has
  spacing ``step / 2`` and is cropped by ``step / 4``); :func:`auto_step` scales it with the width so the
  map error of a wide-angle lens stays about the same (~0.04 px, tested < 0.1 px at 1080p) at any size.
- Chroma (4:2:0, centre siting as JPEG / MPEG-1: chroma ``(xc, yc)`` sits at luma ``(2 xc + 0.5, 2 yc +
  0.5)``): the same nodes in chroma pixels, ``(luma - 0.5) / 2`` (:meth:`CoarseGrid.chroma`). H.264's
  default "left" siting sits a quarter chroma pixel to the left in *both* input and output, which the warp
  keeps up to ``|dM/dx - 1| / 4`` chroma px (< 0.03 px for zooms within 10 % of 1).
- ``sparse``: the geometry is evaluated on every ``sparse``-th node only and interpolated to the others by
  separable cubic Lagrange interpolation (:func:`coarse_source_map`, :func:`auto_sparse`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from fwstab.geometry import xp
from fwstab.geometry.camera import CameraModel
from fwstab.warp.core import OutputLens, output_to_source


# ---------------------------------------------------------------------------------------- the nodes
def coarse_axis(n: int, step: int) -> np.ndarray:
    """Output positions ``j * step - 0.5`` of the coarse samples along an axis of ``n`` pixels."""
    if step < 4 or step % 4:
        raise ValueError(f"map step must be a positive multiple of 4, got {step}")
    count = math.ceil((n - 0.5) / step) + 1
    return np.arange(count, dtype=np.float64) * step - 0.5


def coarse_points(width: int, height: int, step: int) -> np.ndarray:
    """Coarse output pixel positions ``(Hc, Wc, 2)`` (x, y), float64."""
    gx, gy = np.meshgrid(coarse_axis(width, step), coarse_axis(height, step))
    return np.stack([gx, gy], axis=-1)


def auto_step(width: int) -> int:
    """Grid step for an output ``width`` px wide: 16 at 1920 (scaled with the width, a multiple of 4 in
    [4, 16]): the map's curvature in pixels grows as the image shrinks."""
    return int(max(4, min(16, 4 * (int(width) // 480))))


def auto_sparse(width: int, step: int) -> int:
    """How many nodes apart :func:`coarse_source_map` evaluates the geometry (``sparse``): a spacing of
    about ``width / 30`` px (64 px at 1920 wide, the map's curvature scaling with the image), at least every
    node."""
    return max(1, (int(width) // 30) // int(step))


@dataclass(frozen=True)
class CoarseGrid:
    """One frame's warp: ``luma (Hc, Wc, 2)`` float32 C-contiguous, the source pixel ``(u, v)`` of output
    node ``(j step - 0.5, i step - 0.5)`` (module docstring), for a ``width x height`` output. Built from
    any float array of the right shape (checked; converted without a copy when it already fits)."""

    width: int
    height: int
    step: int
    luma: np.ndarray

    def __post_init__(self) -> None:
        g = np.ascontiguousarray(self.luma, dtype=np.float32)
        expect = (len(coarse_axis(self.height, self.step)), len(coarse_axis(self.width, self.step)), 2)
        if g.shape != expect:
            raise ValueError(f"coarse map is {g.shape}, expected {expect} for {self.width}x{self.height}/{self.step}")
        for name, value in (("width", int(self.width)), ("height", int(self.height)), ("step", int(self.step))):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "luma", g)

    def chroma(self) -> np.ndarray:
        """The same nodes in 4:2:0 chroma pixels, ``(luma - 0.5) / 2`` (spacing ``step / 2``), float32."""
        return (self.luma - np.float32(0.5)) * np.float32(0.5)


@dataclass(frozen=True)
class GridOptions:
    """How :func:`iter_grids` builds the grids: ``step`` (px, a multiple of 4; None: :func:`auto_step`),
    ``sparse`` (None: :func:`auto_sparse`), ``batch`` frames per numpy program."""

    step: int | None = None
    sparse: int | None = None
    batch: int = 8

    @classmethod
    def from_config(cls, warp_cfg: Any) -> GridOptions:
        """From the stabilize config's ``warp`` group: ``map_step``, ``map_sparse`` (``auto`` = None), ``batch``."""

        def opt(v: Any) -> int | None:
            return None if v is None or str(v) == "auto" else int(v)

        return cls(step=opt(warp_cfg.map_step), sparse=opt(warp_cfg.map_sparse), batch=int(warp_cfg.batch))

    def resolve(self, width: int) -> tuple[int, int]:
        """``(step, sparse)`` for an output ``width`` px wide."""
        step = auto_step(width) if self.step is None else int(self.step)
        return step, auto_sparse(width, step) if self.sparse is None else int(self.sparse)


# ---------------------------------------------------------------------------------------- the maps
def lagrange_matrix(n_out: int, factor: int) -> np.ndarray:
    """Weights ``(n_out, n_out // factor + 4)`` of 4-point (cubic) Lagrange interpolation from nodes every
    ``factor`` samples, with one node of margin before and two after (node ``k`` at sample ``(k - 1) *
    factor``): exact at the nodes, error ``O(h^4)`` for smooth functions."""
    i = np.arange(n_out)
    k0 = i // factor
    t = (i - k0 * factor) / factor
    a, b, c, d = t + 1, t, t - 1, t - 2
    w = np.stack([-b * c * d / 6, a * c * d / 2, -a * b * d / 2, a * b * c / 6], axis=-1)
    m = np.zeros((n_out, (n_out - 1) // factor + 4))
    for j in range(4):
        m[i, k0 + j] = w[:, j]
    return m


def lagrange_apply(g: np.ndarray, n_out: int, factor: int, axis: int) -> np.ndarray:
    """``g`` interpolated along ``axis`` to ``n_out`` samples as :func:`lagrange_matrix` ``@ g`` does (its four
    non-zero weights per row, summed in order): element by element, no BLAS call."""
    i = np.arange(n_out)
    k0 = i // factor
    t = (i - k0 * factor) / factor
    a, b, c, d = t + 1, t, t - 1, t - 2
    w = (-b * c * d / 6, a * c * d / 2, -a * b * d / 2, a * b * c / 6)
    shape = [1] * g.ndim
    shape[axis] = n_out
    out = np.take(g, k0, axis=axis) * w[0].reshape(shape)
    for j in range(1, 4):
        out += np.take(g, k0 + j, axis=axis) * w[j].reshape(shape)
    return out


def _np_dtype(dtype: Any) -> np.dtype:
    """A numpy dtype of ``dtype`` (a numpy or torch float dtype)."""
    return np.dtype(str(dtype).removeprefix("torch.")) if xp.is_torch_dtype(dtype) else np.dtype(dtype)


def upsample2(a: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """``(B, h, w)`` interpolated bilinearly to the nodes halfway between (``(B, 2h - 1, 2w - 1)``, cropped to
    ``rows x cols``) with the arithmetic of ``interpolate(..., mode="bilinear", align_corners=True)``: the four
    neighbours weighted and summed in order, ``((a w00 + b w01) + c w10) + d w11``."""
    B, h, w = a.shape
    half, quarter = a.dtype.type(0.5), a.dtype.type(0.25)
    out = np.empty((B, 2 * h - 1, 2 * w - 1), a.dtype)
    out[:, ::2, ::2] = a
    out[:, ::2, 1::2] = a[..., :-1] * half + a[..., 1:] * half
    out[:, 1::2, ::2] = a[:, :-1] * half + a[:, 1:] * half
    nw, ne, sw, se = a[:, :-1, :-1], a[:, :-1, 1:], a[:, 1:, :-1], a[:, 1:, 1:]
    out[:, 1::2, 1::2] = ((nw * quarter + ne * quarter) + sw * quarter) + se * quarter
    return out[:, :rows, :cols]


def coarse_source_map(
    camera: CameraModel,
    K_out: Any,
    q_virtual: Any,
    q_rows: Any,
    *,
    width: int,
    height: int,
    step: int = 16,
    sparse: int = 1,
    iterations: int = 3,
    two_level: bool = True,
    dtype: Any = np.float32,
    lens: OutputLens | None = None,
) -> np.ndarray:
    """Source pixels on the coarse grid, ``(B, Hc, Wc, 2)`` float32, of ``B`` frames: ``K_out (B, 3, 3)`` or
    ``(3, 3)``, ``q_virtual (B, 4)``, ``q_rows (B, R, 4)`` (a single frame may pass ``(4,)`` and ``(R, 4)``;
    arrays or tensors, computed in numpy). The geometry is :func:`~fwstab.warp.core.output_to_source` with the
    row orientation extrapolated beyond the sensor rows (smooth across the source border).

    ``sparse > 1``: evaluated (landing rows converged by ``max(iterations, 4)`` secant steps) only on every
    ``sparse``-th node, with a margin, and interpolated to the grid by separable cubic Lagrange interpolation
    (fourth-order accurate; ``sparse = 4`` at step 16 is a 64 px grid, ~16x fewer projections, within ~0.01
    px of the full grid on a wide-angle lens).

    ``sparse = 1``, ``two_level`` (default): the landing rows are searched the same way on every other node,
    interpolated bilinearly to the full grid and refined there by one projection: a quarter of the points
    search, and the result converges where 3 plain steps do not (fast rotation), at an added ``rho`` x (row
    interpolation error ~0.2 px) <~ 0.02 px. Else ``iterations`` plain steps. ``dtype``: float32 (default)
    is faster and within 1e-3 px of float64 (a numpy or torch dtype). ``lens``: the output projection (None:
    rectilinear).
    """
    K_out, q_virtual, q_rows = (np.asarray(xp.to_numpy(a), dtype=np.float64) for a in (K_out, q_virtual, q_rows))
    dtype = _np_dtype(dtype)
    pts = coarse_points(width, height, step)
    hc, wc = pts.shape[:2]

    def project(p: np.ndarray, n_iter: int, dt: np.dtype, **kw: Any) -> np.ndarray:
        p = p.reshape(-1, 2)
        return output_to_source(
            p, K_out, q_virtual, q_rows, camera, n_iter, extrapolate_rows=True, dtype=dt, lens=lens, **kw
        )

    def searched(gx: np.ndarray, gy: np.ndarray, dt: np.dtype) -> np.ndarray:
        """Source points of output pixels ``(gx, gy)``, landing rows converged by secant steps."""
        return project(np.stack([gx, gy], -1), max(iterations, 4), dt, secant=True)

    if sparse > 1:
        ny, nx = (hc - 1) // sparse + 4, (wc - 1) // sparse + 4  # the nodes of lagrange_matrix
        s = step * sparse
        gx, gy = np.meshgrid((np.arange(nx) - 1.0) * s - 0.5, (np.arange(ny) - 1.0) * s - 0.5)
        src = searched(gx, gy, np.dtype(np.float64) if dtype == np.float64 else np.dtype(np.float32))
        g = src.astype(np.float64).reshape(-1, ny, nx, 2)
        return lagrange_apply(lagrange_apply(g, wc, sparse, axis=2), hc, sparse, axis=1).astype(np.float32)
    if not two_level or min(hc, wc) < 4:
        return project(pts, iterations, dtype).reshape(-1, *pts.shape).astype(np.float32)
    ha, wa = hc // 2 + 1, wc // 2 + 1  # every other point, one beyond the end when the count is even
    gx, gy = np.meshgrid(np.arange(wa) * 2.0 * step - 0.5, np.arange(ha) * 2.0 * step - 0.5)
    coarse_a = searched(gx, gy, dtype)
    ya = coarse_a[..., 1].reshape(-1, ha, wa)
    y0 = upsample2(ya, hc, wc).reshape(ya.shape[0], -1)
    return project(pts, 1, dtype, rows0=y0).reshape(-1, *pts.shape).astype(np.float32)


def iter_grids(
    camera: CameraModel,
    K_out: Any,
    q_virtual: Any,
    q_rows: Any,
    *,
    width: int,
    height: int,
    options: GridOptions = GridOptions(),
    lens: OutputLens | None = None,
) -> Iterator[CoarseGrid]:
    """The grids of ``N`` frames in order for a ``width x height`` output: ``K_out (N, 3, 3)`` or ``(3, 3)``
    (:func:`~fwstab.warp.core.output_K`), ``q_virtual (N, 4)``, ``q_rows (N, R, 4)`` (rows spread evenly over
    the source, :mod:`fwstab.warp.core`); ``lens``: the output projection (None: rectilinear). Computed
    ``options.batch`` frames at a time; holds one batch (a few hundred kB at 1080p)."""
    step, sparse = options.resolve(width)
    batch = max(1, int(options.batch))
    qv, qr, K = (np.asarray(xp.to_numpy(a), dtype=np.float64) for a in (q_virtual, q_rows, K_out))
    n = qv.shape[0]
    K = np.broadcast_to(K, (n, 3, 3)) if K.ndim == 2 else K
    for s in range(0, n, batch):
        e = min(n, s + batch)
        coarse = coarse_source_map(
            camera, K[s:e], qv[s:e], qr[s:e], width=width, height=height, step=step, sparse=sparse, lens=lens
        )
        for c in coarse:
            yield CoarseGrid(width, height, step, c)

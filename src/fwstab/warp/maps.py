"""Dense source maps for ``cv2.remap`` from a coarse grid, the YUV 4:2:0 / BGR warps, and the same warp in
torch (``grid_sample``) for the training losses.

Geometry is :func:`fwstab.warp.core.output_to_source` (SPEC 5.8): output pixel -> virtual ray -> world -> the
real camera at the row that ray lands on -> source pixel through the lens. Conventions:

- pixels as OpenCV: the centre of the top-left pixel is ``(0, 0)``; a map holds, per output pixel, the
  source pixel ``(u, v)`` it samples (what ``cv2.remap`` expects);
- the coarse map is evaluated at ``x_j = j * step - 0.5`` (``y`` likewise), ``j = 0 .. ceil((W - 0.5) /
  step)``: the grid covers the whole image (last row and column included) and sits exactly where
  ``cv2.resize(INTER_LINEAR)`` by the integer factor ``step`` puts its samples once the result is cropped by
  ``step / 2``, so the dense map is exact bilinear interpolation of the grid (no edge clamping). For pure
  rotation with rolling shutter at 1080p, ``step = 16`` is within ~0.04 px of the per-pixel map (tested
  < 0.1 px); :func:`auto_step` scales the step with the width to keep that at other sizes;
- chroma (4:2:0, centre siting as JPEG / MPEG-1: chroma ``(xc, yc)`` sits at luma ``(2 xc + 0.5, 2 yc +
  0.5)``): its map is ``(M_luma(2 xc + 0.5, 2 yc + 0.5) - 0.5) / 2``, from the same grid resized by
  ``step / 2`` and cropped by ``step / 4`` (``step`` is a multiple of 4). H.264's default "left" siting
  sits a quarter chroma pixel to the left in *both* input and output, which the warp keeps up to
  ``|dM/dx - 1| / 4`` chroma px (< 0.03 px for zooms within 10 % of 1);
- fixed point (``fixed_point=True``): ``cv2.convertMaps`` to ``CV_16SC2`` + interpolation table, source
  coordinates quantized to 1/32 px. With OpenCV 5 remapping the float maps directly was faster (5.2 vs
  6.1 ms for a 1080p luma plane, plus the 1.2 ms conversion saved), so the stabilize app defaults to float;
- torch: :func:`warp_torch` samples with ``grid_sample(align_corners=False)``, where pixel ``u`` of a ``W``
  wide image is ``(2 u + 1) / W - 1``: the same pixel-centre convention as ``cv2.remap``; outside the
  source both give zeros (``BORDER_CONSTANT`` / ``padding_mode="zeros"``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import cv2
import numpy as np
import torch

from fwstab.geometry.camera import CameraModel
from fwstab.warp.core import output_to_source
from fwstab.warp.native import CoarseMaps, warp_yuv420_native

Tensor = torch.Tensor
Planes = tuple[np.ndarray, np.ndarray, np.ndarray]


# ------------------------------------------------------------------------------------- coarse geometry
def coarse_axis(n: int, step: int) -> np.ndarray:
    """Output positions ``j * step - 0.5`` of the coarse samples along an axis of ``n`` pixels."""
    if step < 4 or step % 4:
        raise ValueError(f"map step must be a positive multiple of 4, got {step}")
    count = math.ceil((n - 0.5) / step) + 1
    return np.arange(count, dtype=np.float64) * step - 0.5


def auto_step(width: int) -> int:
    """Map step for an output ``width`` px wide: 16 at 1920 (scaled with the width, a multiple of 4 in
    [4, 16]), which keeps the coarse-map error of a wide-angle lens at about the same ~0.04 px at any size
    (the map's curvature in pixels grows as the image shrinks)."""
    return int(max(4, min(16, 4 * (int(width) // 480))))


def auto_sparse(width: int, step: int) -> int:
    """How many coarse points apart :func:`coarse_source_map` evaluates the geometry (``sparse``): a spacing
    of about ``width / 30`` px (64 px at 1920 wide, the map's curvature scaling with the image), at least
    every point."""
    return max(1, (int(width) // 30) // int(step))


def coarse_points(width: int, height: int, step: int) -> np.ndarray:
    """Coarse output pixel positions ``(Hc, Wc, 2)`` (x, y), float64."""
    gx, gy = np.meshgrid(coarse_axis(width, step), coarse_axis(height, step))
    return np.stack([gx, gy], axis=-1)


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


@torch.no_grad()
def coarse_source_map(
    camera: CameraModel,
    K_out: np.ndarray | Tensor,
    q_virtual: np.ndarray | Tensor,
    q_rows: np.ndarray | Tensor,
    out_w: int,
    out_h: int,
    step: int = 16,
    iterations: int = 3,
    two_level: bool = True,
    dtype: torch.dtype = torch.float32,
    sparse: int = 1,
) -> np.ndarray:
    """Source pixels on the coarse grid, ``(B, Hc, Wc, 2)`` float32, of ``B`` frames: ``K_out (B, 3, 3)`` or
    ``(3, 3)``, ``q_virtual (B, 4)``, ``q_rows (B, R, 4)`` (a single frame may pass ``(4,)`` and ``(R, 4)``).
    The geometry is :func:`~fwstab.warp.core.output_to_source` with the row orientation extrapolated beyond
    the sensor rows (smooth across the source border).

    ``sparse > 1``: the geometry is evaluated (landing rows converged by ``max(iterations, 4)`` secant steps)
    only on every ``sparse``-th grid point, with a margin, and interpolated to the grid by separable cubic
    Lagrange interpolation (fourth-order accurate; ``sparse = 4`` at step 16 is a 64 px grid, ~16x fewer
    projections, within ~0.01 px of the full grid on a wide-angle lens).

    ``sparse = 1``, ``two_level`` (default): the landing rows are searched the same way on every other grid
    point, interpolated bilinearly to the full grid and refined there by one projection: a quarter of the
    points search, the result converges where 3 plain steps do not (fast rotation), at an added ``rho`` x
    (row interpolation error ~0.2 px) <~ 0.02 px. Else ``iterations`` plain steps, as ``output_to_source``.
    ``dtype``: float32 (default) is ~1.7x faster and within 1e-3 px of float64.
    """
    pts = coarse_points(out_w, out_h, step)
    hc, wc = pts.shape[:2]

    def project(p: np.ndarray, n_iter: int, dt: torch.dtype, **kw) -> Tensor:
        p = p.reshape(-1, 2)
        return output_to_source(p, K_out, q_virtual, q_rows, camera, n_iter, extrapolate_rows=True, dtype=dt, **kw)

    def searched(gx: np.ndarray, gy: np.ndarray, dt: torch.dtype) -> Tensor:
        """Source points of output pixels ``(gx, gy)``, landing rows converged by secant steps."""
        return project(np.stack([gx, gy], -1), max(iterations, 4), dt, secant=True)

    if sparse > 1:
        my, mx = lagrange_matrix(hc, sparse), lagrange_matrix(wc, sparse)
        s = step * sparse
        gx, gy = np.meshgrid((np.arange(mx.shape[1]) - 1.0) * s - 0.5, (np.arange(my.shape[1]) - 1.0) * s - 0.5)
        src = searched(gx, gy, torch.float64 if dtype == torch.float64 else torch.float32).to(torch.float64)
        g = src.reshape(-1, my.shape[1], mx.shape[1], 2)
        out = torch.einsum("iy,byxc,jx->bijc", torch.as_tensor(my), g, torch.as_tensor(mx))
        return out.to(torch.float32).numpy()
    if not two_level or min(hc, wc) < 4:
        return project(pts, iterations, dtype).reshape(-1, *pts.shape).to(torch.float32).numpy()
    ha, wa = hc // 2 + 1, wc // 2 + 1  # every other point, one beyond the end when the count is even
    gx, gy = np.meshgrid(np.arange(wa) * 2.0 * step - 0.5, np.arange(ha) * 2.0 * step - 0.5)
    coarse_a = searched(gx, gy, dtype)
    ya = coarse_a[..., 1].reshape(-1, 1, ha, wa)
    y0 = torch.nn.functional.interpolate(ya, size=(2 * ha - 1, 2 * wa - 1), mode="bilinear", align_corners=True)
    y0 = y0[:, 0, :hc, :wc].reshape(ya.shape[0], -1)
    return project(pts, 1, dtype, rows0=y0).reshape(-1, *pts.shape).to(torch.float32).numpy()


# --------------------------------------------------------------------------------------- dense maps
@dataclass(frozen=True)
class RemapMaps:
    """``cv2.remap`` maps of one frame: ``luma = (map1, map2)`` for the ``height x width`` output (``map2``
    is the interpolation table of a fixed-point map, None for a float map), ``chroma`` likewise for the
    half-resolution 4:2:0 planes (``ceil(h / 2) x ceil(w / 2)``) or None."""

    width: int
    height: int
    luma: tuple[np.ndarray, np.ndarray | None]
    chroma: tuple[np.ndarray, np.ndarray | None] | None
    fixed_point: bool

    def dense(self, plane: str = "luma") -> np.ndarray:
        """The map as float32 source coordinates ``(h, w, 2)`` (decoding a fixed-point map)."""
        m1, m2 = self.luma if plane == "luma" else self.chroma  # type: ignore[misc]
        if m2 is None:
            return np.ascontiguousarray(m1)
        return cv2.convertMaps(m1, m2, cv2.CV_32FC2)[0]


def _upsample(
    coarse: np.ndarray, factor: int, offset: int, w: int, h: int, out: np.ndarray | None = None
) -> np.ndarray:
    hc, wc = coarse.shape[:2]
    if out is not None and out.shape != (hc * factor, wc * factor, 2):
        raise ValueError(f"map buffer is {out.shape}, needs {(hc * factor, wc * factor, 2)}")
    big = cv2.resize(coarse, (wc * factor, hc * factor), dst=out, interpolation=cv2.INTER_LINEAR)
    return big[offset : offset + h, offset : offset + w]


def map_buffers(out_w: int, out_h: int, step: int, chroma: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Reusable storage for :func:`maps_from_coarse` (``buffers=``): the padded luma and chroma float
    maps (saves allocating and page-faulting ~20 MB per 1080p frame)."""
    hc, wc = len(coarse_axis(out_h, step)), len(coarse_axis(out_w, step))
    luma = np.empty((hc * step, wc * step, 2), np.float32)
    ch = np.empty((hc * step // 2, wc * step // 2, 2), np.float32) if chroma else None
    return luma, ch


def _finish(dense: np.ndarray, fixed_point: bool) -> tuple[np.ndarray, np.ndarray | None]:
    if fixed_point:
        m1, m2 = cv2.convertMaps(dense, None, cv2.CV_16SC2)
        return m1, m2
    return dense, None  # a cropped view: cv2.remap takes strided maps without a copy


def maps_from_coarse(
    coarse: np.ndarray,
    out_w: int,
    out_h: int,
    step: int = 16,
    chroma: bool = True,
    fixed_point: bool = True,
    buffers: tuple[np.ndarray, np.ndarray | None] | None = None,
) -> RemapMaps:
    """Dense maps of one frame from its coarse map ``(Hc, Wc, 2)`` (:func:`coarse_source_map`). ``buffers``
    (:func:`map_buffers`): float maps are written there (the returned maps are views of them)."""
    coarse = np.ascontiguousarray(coarse, dtype=np.float32)
    expect = (len(coarse_axis(out_h, step)), len(coarse_axis(out_w, step)))
    if coarse.shape[:2] != expect or coarse.shape[2] != 2:
        raise ValueError(f"coarse map is {coarse.shape}, expected {(*expect, 2)} for {out_w}x{out_h}/{step}")
    bl, bc = (None, None) if buffers is None else buffers
    luma = _finish(_upsample(coarse, step, step // 2, out_w, out_h, bl), fixed_point)
    ch = None
    if chroma:
        cc = (coarse - np.float32(0.5)) * np.float32(0.5)
        ch = _finish(_upsample(cc, step // 2, step // 4, (out_w + 1) // 2, (out_h + 1) // 2, bc), fixed_point)
    return RemapMaps(int(out_w), int(out_h), luma, ch, bool(fixed_point))


def remap_maps(
    camera: CameraModel,
    K_out: np.ndarray | Tensor,
    q_virtual: np.ndarray | Tensor,
    q_rows: np.ndarray | Tensor,
    out_w: int,
    out_h: int,
    step: int = 16,
    chroma: bool = True,
    fixed_point: bool = True,
    sparse: int | None = None,
) -> RemapMaps:
    """Maps for one frame: ``K_out (3, 3)`` (:func:`~fwstab.warp.core.output_K`), virtual orientation
    ``q_virtual (4,)``, real orientations ``q_rows (R, 4)`` of rows spread evenly over the source;
    ``sparse``: see :func:`coarse_source_map` (None: :func:`auto_sparse`)."""
    sparse = auto_sparse(out_w, step) if sparse is None else sparse
    coarse = coarse_source_map(camera, K_out, q_virtual, q_rows, out_w, out_h, step, sparse=sparse)[0]
    return maps_from_coarse(coarse, out_w, out_h, step, chroma, fixed_point)


def iter_maps(
    camera: CameraModel,
    K_out: np.ndarray | Tensor,
    q_virtual: np.ndarray | Tensor,
    q_rows: np.ndarray | Tensor,
    out_w: int,
    out_h: int,
    step: int = 16,
    chroma: bool = True,
    fixed_point: bool = True,
    batch: int = 8,
    ring: int = 0,
    sparse: int | None = None,
    kernel: str = "opencv",
) -> Iterator[RemapMaps | CoarseMaps]:
    """The maps of ``N`` frames in order, the coarse maps computed ``batch`` frames at a time (one small
    tensor program per batch); ``K_out (N, 3, 3)``, ``q_virtual (N, 4)``, ``q_rows (N, R, 4)``. Holds one
    batch of coarse maps (a few hundred kB) and yields one frame's dense maps at a time. ``ring > 0``: float
    maps are written into ``ring`` rotating buffers, so a yielded map is overwritten ``ring`` maps later --
    the consumer must be done with it by then (the pipeline keeps at most ``ring - 2`` in flight). ``sparse``:
    the geometry is evaluated on every ``sparse``-th coarse point (:func:`coarse_source_map`; None:
    :func:`auto_sparse`). ``kernel="native"``: yields each frame's :class:`~fwstab.warp.native.CoarseMaps`
    instead (no dense maps; ``fixed_point`` and ``ring`` unused)."""
    if kernel not in ("opencv", "native"):
        raise ValueError(f"kernel must be opencv or native, got {kernel!r}")
    sparse = auto_sparse(out_w, step) if sparse is None else sparse
    qv, qr, K = (torch.as_tensor(np.asarray(a), dtype=torch.float64) for a in (q_virtual, q_rows, K_out))
    n = qv.shape[0]
    K = K.expand(n, 3, 3) if K.dim() == 2 else K
    native = kernel == "native"
    pool = [map_buffers(out_w, out_h, step, chroma) for _ in range(int(ring))] if not (fixed_point or native) else []
    k = 0
    for s in range(0, n, max(1, int(batch))):
        e = min(n, s + max(1, int(batch)))
        coarse = coarse_source_map(camera, K[s:e], qv[s:e], qr[s:e], out_w, out_h, step, sparse=sparse)
        for c in coarse:
            if native:
                yield CoarseMaps.from_coarse(c, out_w, out_h, step)
                continue
            yield maps_from_coarse(c, out_w, out_h, step, chroma, fixed_point, pool[k % len(pool)] if pool else None)
            k += 1


# -------------------------------------------------------------------------------------------- warps
def _remap(src: np.ndarray, m: tuple[np.ndarray, np.ndarray | None], border: float, dst=None) -> np.ndarray:
    return cv2.remap(src, m[0], m[1], cv2.INTER_LINEAR, dst=dst, borderMode=cv2.BORDER_CONSTANT, borderValue=border)


def warp_yuv420(
    planes: Planes,
    maps: RemapMaps | CoarseMaps,
    out: Planes | None = None,
    border: tuple[int, int, int] = (16, 128, 128),
) -> Planes:
    """Warp the Y, U, V planes of a 4:2:0 frame (uint8 ``(H, W)``, ``(ceil(H/2), ceil(W/2))`` x 2). ``out``:
    preallocated destination planes (written in place); ``border``: the values outside the source (video
    black, limited range). ``maps``: dense maps (``cv2.remap``) or coarse grids (the native kernel,
    :mod:`fwstab.warp.native`)."""
    if isinstance(maps, CoarseMaps):
        return warp_yuv420_native(planes, maps, out, border)
    if maps.chroma is None:
        raise ValueError("these maps have no chroma part (remap_maps(..., chroma=True))")
    o = (None, None, None) if out is None else out
    ms = (maps.luma, maps.chroma, maps.chroma)
    return tuple(_remap(p, m, b, d) for p, m, b, d in zip(planes, ms, border, o, strict=True))  # type: ignore


def warp_bgr(img: np.ndarray, maps: RemapMaps, border: int = 0) -> np.ndarray:
    """Warp a BGR (or any interleaved) image with the luma maps."""
    return _remap(img, maps.luma, border)


# -------------------------------------------------------------------------------------------- torch
def warp_torch(
    images: Tensor,
    K_out: Tensor,
    q_virtual: Tensor,
    q_rows: Tensor,
    camera: CameraModel,
    out_h: int,
    out_w: int,
    iterations: int = 6,
    return_mask: bool = False,
) -> Tensor | tuple[Tensor, Tensor]:
    """Differentiable warp ``(B, C, H, W)`` float -> ``(B, C, out_h, out_w)`` by ``grid_sample``.

    ``K_out (B, 3, 3)`` or ``(3, 3)``, ``q_virtual (B, 4)``, ``q_rows (B, R, 4)``; ``camera`` is the source
    lens at any resolution: when the images are another size, source pixels are scaled pixel-centre-aware
    (``u' = (u + 0.5) W / camera.width - 0.5``). Bilinear, zeros outside, ``align_corners=False`` with pixel
    ``u`` at ``(2 u + 1) / W - 1`` (the ``cv2.remap`` pixel-centre convention). Gradients flow to the
    orientations (and ``K_out``). ``return_mask``: also the ``(B, 1, out_h, out_w)`` mask of output pixels
    whose source lies inside the image. ``iterations`` (of the landing-row fixed point) defaults to 6, not
    ``output_to_source``'s 3: the plain iteration contracts by ``rho ~ f omega readout / H`` per step (~0.1
    at the ~10 rad/s of a flapping wing), where 3 steps leave up to ~0.4 px and 6 leave < 0.001 px.
    """
    B, _, H, W = images.shape
    dt = torch.float64
    ys, xs = torch.meshgrid(
        torch.arange(out_h, dtype=dt, device=images.device),
        torch.arange(out_w, dtype=dt, device=images.device),
        indexing="ij",
    )
    p = torch.stack([xs, ys], dim=-1).reshape(1, -1, 2)
    K = K_out.to(dt)
    K = K.expand(B, 3, 3) if K.dim() == 2 else K
    src = output_to_source(p, K, q_virtual.to(dt), q_rows.to(dt), camera, iterations)  # (B, N, 2)
    u = (src[..., 0] + 0.5) * (W / camera.width) - 0.5
    v = (src[..., 1] + 0.5) * (H / camera.height) - 0.5
    grid = torch.stack([(2 * u + 1) / W - 1, (2 * v + 1) / H - 1], dim=-1).reshape(B, out_h, out_w, 2)
    out = torch.nn.functional.grid_sample(
        images, grid.to(images.dtype), mode="bilinear", padding_mode="zeros", align_corners=False
    )
    if not return_mask:
        return out
    inside = (u >= -0.5) & (u <= W - 0.5) & (v >= -0.5) & (v <= H - 0.5)
    return out, inside.reshape(B, 1, out_h, out_w).to(images.dtype)

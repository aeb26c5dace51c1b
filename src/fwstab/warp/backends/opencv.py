"""The OpenCV warp backend: the coarse grid upsampled to dense ``cv2.remap`` maps, then ``cv2.remap``.

- Dense maps: the luma grid resized by ``step`` (``cv2.resize(INTER_LINEAR)``) and cropped by ``step / 2``,
  the chroma grid by ``step / 2`` and ``step / 4``: exact bilinear interpolation of the grid (node placement
  and chroma siting: :mod:`fwstab.warp.grid`). A map holds, per output pixel, the source pixel ``(u, v)`` it
  samples, pixel centres as OpenCV.
- Fixed point (``fixed_point=True``): ``cv2.convertMaps`` to ``CV_16SC2`` + interpolation table (source
  coordinates quantized to 1/32 px); float maps (the default, ``warp.fixed_point``) skip the conversion and
  remapped faster with OpenCV 5.
- Sampling: bilinear, ``BORDER_CONSTANT`` (the border value outside the source).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from fwstab.warp.backends.base import VIDEO_BLACK, Planes
from fwstab.warp.grid import CoarseGrid, coarse_axis

MapPair = tuple[np.ndarray, np.ndarray | None]


@dataclass(frozen=True)
class RemapMaps:
    """``cv2.remap`` maps of one frame: ``luma = (map1, map2)`` for the ``height x width`` output (``map2``
    is the interpolation table of a fixed-point map, None for a float map), ``chroma`` likewise for the
    half-resolution 4:2:0 planes (``ceil(h / 2) x ceil(w / 2)``) or None."""

    width: int
    height: int
    luma: MapPair
    chroma: MapPair | None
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


def map_buffers(width: int, height: int, step: int, chroma: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Reusable storage for :func:`maps_from_grid` (``buffers=``): the padded luma and chroma float maps
    (saves allocating and page-faulting ~20 MB per 1080p frame)."""
    hc, wc = len(coarse_axis(height, step)), len(coarse_axis(width, step))
    luma = np.empty((hc * step, wc * step, 2), np.float32)
    ch = np.empty((hc * step // 2, wc * step // 2, 2), np.float32) if chroma else None
    return luma, ch


def _finish(dense: np.ndarray, fixed_point: bool) -> MapPair:
    if fixed_point:
        m1, m2 = cv2.convertMaps(dense, None, cv2.CV_16SC2)
        return m1, m2
    return dense, None  # a cropped view: cv2.remap takes strided maps without a copy


def maps_from_grid(
    grid: CoarseGrid,
    *,
    chroma: bool = True,
    fixed_point: bool = False,
    buffers: tuple[np.ndarray, np.ndarray | None] | None = None,
) -> RemapMaps:
    """Dense maps of one frame. ``buffers`` (:func:`map_buffers`): float maps are written there (the returned
    maps are views of them)."""
    w, h, step = grid.width, grid.height, grid.step
    bl, bc = (None, None) if buffers is None else buffers
    luma = _finish(_upsample(grid.luma, step, step // 2, w, h, bl), fixed_point)
    ch = None
    if chroma:
        ch = _finish(_upsample(grid.chroma(), step // 2, step // 4, (w + 1) // 2, (h + 1) // 2, bc), fixed_point)
    return RemapMaps(w, h, luma, ch, bool(fixed_point))


def _remap(src: np.ndarray, m: MapPair, border: float, dst=None) -> np.ndarray:
    return cv2.remap(src, m[0], m[1], cv2.INTER_LINEAR, dst=dst, borderMode=cv2.BORDER_CONSTANT, borderValue=border)


def warp_yuv420(
    planes: Planes, maps: RemapMaps, out: Planes | None = None, border: tuple[int, int, int] = VIDEO_BLACK
) -> Planes:
    """Warp the Y, U, V planes of a 4:2:0 frame with ``cv2.remap`` (``out``, ``border``: as
    :meth:`~fwstab.warp.backends.base.WarpBackend.warp_yuv420`)."""
    if maps.chroma is None:
        raise ValueError("these maps have no chroma part (maps_from_grid(..., chroma=True))")
    o = (None, None, None) if out is None else out
    ms = (maps.luma, maps.chroma, maps.chroma)
    return tuple(_remap(p, m, b, d) for p, m, b, d in zip(planes, ms, border, o, strict=True))  # type: ignore


def warp_bgr(img: np.ndarray, maps: RemapMaps, border: int = 0) -> np.ndarray:
    """Warp a BGR (or any interleaved) image with the luma maps."""
    return _remap(img, maps.luma, border)


class OpenCVBackend:
    """``warp.kernel=opencv``: :func:`maps_from_grid` in :meth:`prepare`, :func:`warp_yuv420` in
    :meth:`warp_yuv420`. ``ring > 0`` (float maps only): the maps are written into ``ring`` rotating buffers,
    so a prepared frame is overwritten ``ring`` frames later -- the consumer must be done with it by then
    (the stabilize pipeline keeps at most ``ring - 2`` in flight)."""

    name = "opencv"

    def __init__(self, *, fixed_point: bool = False, ring: int = 0) -> None:
        self.fixed_point = bool(fixed_point)
        self.ring = int(ring)
        self._pool: list[tuple[np.ndarray, np.ndarray | None]] = []
        self._pool_key: tuple[int, int, int] | None = None
        self._k = 0

    def _buffers(self, grid: CoarseGrid) -> tuple[np.ndarray, np.ndarray | None] | None:
        if self.fixed_point or self.ring <= 0:
            return None
        key = (grid.width, grid.height, grid.step)
        if key != self._pool_key:
            self._pool, self._pool_key, self._k = [map_buffers(*key) for _ in range(self.ring)], key, 0
        buf = self._pool[self._k % self.ring]
        self._k += 1
        return buf

    def prepare(self, grid: CoarseGrid) -> RemapMaps:
        return maps_from_grid(grid, fixed_point=self.fixed_point, buffers=self._buffers(grid))

    def warp_yuv420(
        self, planes: Planes, prepared: RemapMaps, out: Planes | None = None, border: tuple[int, int, int] = VIDEO_BLACK
    ) -> Planes:
        return warp_yuv420(planes, prepared, out, border)

    def __repr__(self) -> str:
        return f"OpenCVBackend(fixed_point={self.fixed_point}, ring={self.ring})"

"""The native warp backend: 8-bit planes warped straight from the coarse grid by a C kernel, no dense maps.

:mod:`fwstab.warp._kernel` (C, ``src/fwstab/warp/_kernel.c``, built by ``pip install``; optional) interpolates
the grid bilinearly to every output pixel on the fly -- exactly the dense map the OpenCV backend builds with
``cv2.resize`` -- and samples the plane there as ``cv2.remap(INTER_LINEAR, BORDER_CONSTANT)`` does (source
point quantized to 1/32 px, integer weights; outside taps take the border value), with AVX2 where the CPU
has it: 8 pixels at a time from three source-row loads and byte shuffles where their taps lie within 16 bytes
and three rows (zoom >= 1, a roll under ~8 deg), else from gathers (the scalar path gives identical pixels).
The U and V planes of 4:2:0 share one pass. Pixels match exact bilinear sampling at the dense maps' points
except a few in 10^4 (1/32 px rounding), and ``cv2.remap`` within 3 grey levels (OpenCV rounds its bilinear
weights); tests/warp/test_warp_backends.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fwstab.errors import InputError
from fwstab.warp.backends.base import VIDEO_BLACK, Planes
from fwstab.warp.grid import CoarseGrid

try:
    from fwstab.warp import _kernel
except ImportError as _err:  # not compiled (no C compiler at install time)
    _kernel = None
    _IMPORT_ERROR = str(_err)
else:
    _IMPORT_ERROR = ""


def available() -> bool:
    """Whether the compiled kernel is importable."""
    return _kernel is not None


def import_error() -> str:
    """Why the kernel is not importable ("" when it is)."""
    return _IMPORT_ERROR


def isa() -> str | None:
    """The instruction set the kernel uses on this CPU (``avx2`` or ``scalar``); None when not built."""
    return None if _kernel is None else str(_kernel.isa())


def warp_planes(
    srcs: tuple[np.ndarray, ...] | list[np.ndarray],
    dsts: tuple[np.ndarray, ...] | list[np.ndarray],
    grid: np.ndarray,
    spacing: int,
    borders: tuple[int, ...] | list[int],
    simd: bool = True,
) -> None:
    """Warp 1–4 same-shape uint8 planes ``srcs`` into ``dsts`` (same-shape, writable; any row stride) by the
    coarse ``grid (Hc, Wc, 2)`` of node spacing ``spacing`` output pixels; ``borders``: each plane's value
    outside its source. ``simd=False`` forces the scalar path (tests). Releases the GIL."""
    if _kernel is None:
        raise InputError(None, f"the native warp kernel is not built ({_IMPORT_ERROR})")
    for s in srcs:
        for d in dsts:
            if np.may_share_memory(s, d):
                raise ValueError("the native warp cannot write into its source")
    g = np.ascontiguousarray(grid, dtype=np.float32)
    _kernel.warp(list(srcs), list(dsts), g, int(spacing), list(borders), simd)


@dataclass(frozen=True)
class NativeMaps:
    """What the kernel warps one frame with: its grid and the chroma grid (:meth:`CoarseGrid.chroma`)."""

    grid: CoarseGrid
    chroma: np.ndarray

    @classmethod
    def of(cls, grid: CoarseGrid) -> NativeMaps:
        return cls(grid, np.ascontiguousarray(grid.chroma()))


def warp_yuv420(
    planes: Planes, maps: NativeMaps, out: Planes | None = None, border: tuple[int, int, int] = VIDEO_BLACK
) -> Planes:
    """Warp the Y, U, V planes of a 4:2:0 frame with the kernel (Y, then U and V in one pass); ``out``,
    ``border``: as :meth:`~fwstab.warp.backends.base.WarpBackend.warp_yuv420`."""
    g = maps.grid
    if out is None:
        cw, ch = (g.width + 1) // 2, (g.height + 1) // 2
        out = (
            np.empty((g.height, g.width), np.uint8),
            np.empty((ch, cw), np.uint8),
            np.empty((ch, cw), np.uint8),
        )
    y, u, v = planes
    warp_planes((y,), (out[0],), g.luma, g.step, (border[0],))
    warp_planes((u, v), (out[1], out[2]), maps.chroma, g.step // 2, (border[1], border[2]))
    return out


class NativeBackend:
    """``warp.kernel=native``: :meth:`prepare` only computes the chroma grid; the kernel warps from the grids."""

    name = "native"

    def prepare(self, grid: CoarseGrid) -> NativeMaps:
        return NativeMaps.of(grid)

    def warp_yuv420(
        self,
        planes: Planes,
        prepared: NativeMaps,
        out: Planes | None = None,
        border: tuple[int, int, int] = VIDEO_BLACK,
    ) -> Planes:
        return warp_yuv420(planes, prepared, out, border)

    def __repr__(self) -> str:
        return f"NativeBackend(isa={isa()})"

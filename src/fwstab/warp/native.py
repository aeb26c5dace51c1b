"""The native warp kernel: 8-bit planes warped straight from the coarse map, no dense maps.

:mod:`fwstab.warp._kernel` (C, ``src/fwstab/warp/_kernel.c``, built by ``pip install``) interpolates the
coarse grid of :func:`~fwstab.warp.maps.coarse_source_map` bilinearly to every output pixel on the fly --
exactly the dense map :func:`~fwstab.warp.maps.maps_from_coarse` would build with ``cv2.resize`` -- and samples
the plane there as ``cv2.remap(INTER_LINEAR, BORDER_CONSTANT)`` does (source point quantized to 1/32 px, integer
weights; outside taps take the border value), AVX2 gathers where the CPU has them. The U and V planes of 4:2:0
share one pass. A 1080p 4:2:0 frame takes 3.7 ms here against 12–14 ms for the OpenCV path (building the dense
maps + ``cv2.remap`` of the three planes), single-threaded. Pixels match exact bilinear sampling at the dense
maps' points except a few in 10^4 (1/32 px rounding), and ``cv2.remap`` within 3 grey levels (OpenCV rounds
its bilinear weights); tests/test_warp_native.py.

``warp.kernel`` selects: ``native`` (this; an error when it is not built), ``opencv``, or ``auto``: native
when built with the AVX2 path, else OpenCV (the scalar C path is slower than OpenCV's SIMD remap), with a note
saying so (:func:`resolve_kernel`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fwstab.errors import InputError

try:
    from fwstab.warp import _kernel
except ImportError as _err:  # not compiled (no C compiler at install time)
    _kernel = None
    _IMPORT_ERROR = str(_err)
else:
    _IMPORT_ERROR = ""

KERNELS = ("auto", "native", "opencv")
Planes = tuple[np.ndarray, np.ndarray, np.ndarray]


def available() -> bool:
    """Whether the compiled kernel is importable."""
    return _kernel is not None


def isa() -> str | None:
    """The instruction set the kernel uses on this CPU (``avx2`` or ``scalar``); None when not built."""
    return None if _kernel is None else str(_kernel.isa())


def resolve_kernel(name: str) -> tuple[str, str | None]:
    """``warp.kernel`` -> (``native`` | ``opencv``, a note for the user or None)."""
    name = str(name)
    if name not in KERNELS:
        raise InputError(None, f"warp.kernel must be one of {', '.join(KERNELS)}, got {name!r}")
    if name == "opencv":
        return "opencv", None
    if name == "native":
        if _kernel is None:
            raise InputError(
                None,
                "warp.kernel=native: the compiled kernel fwstab.warp._kernel is not built "
                f"({_IMPORT_ERROR}); reinstall with a C compiler (pip install -e .) or use warp.kernel=opencv",
            )
        return "native", None
    if _kernel is None:
        return "opencv", "the native warp kernel is not built (no C compiler at install?): using OpenCV's remap"
    if isa() != "avx2":
        return "opencv", "this CPU has no AVX2 for the native warp kernel: using OpenCV's remap"
    return "native", None


@dataclass(frozen=True)
class CoarseMaps:
    """One frame's warp for the native kernel: the luma grid ``(Hc, Wc, 2)`` float32 (source pixel of output
    pixel ``(j step - 0.5, i step - 0.5)``) and the chroma grid (the same nodes in 4:2:0 chroma pixels,
    ``(luma - 0.5) / 2``, spacing ``step / 2``), for a ``width x height`` output."""

    width: int
    height: int
    step: int
    luma: np.ndarray
    chroma: np.ndarray

    @classmethod
    def from_coarse(cls, coarse: np.ndarray, width: int, height: int, step: int) -> CoarseMaps:
        from fwstab.warp.maps import coarse_axis

        g = np.ascontiguousarray(coarse, dtype=np.float32)
        expect = (len(coarse_axis(height, step)), len(coarse_axis(width, step)), 2)
        if g.shape != expect:
            raise ValueError(f"coarse map is {g.shape}, expected {expect} for {width}x{height}/{step}")
        ch = np.ascontiguousarray((g - np.float32(0.5)) * np.float32(0.5))
        return cls(int(width), int(height), int(step), g, ch)

    def dense(self, plane: str = "luma") -> np.ndarray:
        """The dense float32 map ``(h, w, 2)`` these grids stand for (as the OpenCV path builds it)."""
        from fwstab.warp.maps import maps_from_coarse

        m = maps_from_coarse(self.luma, self.width, self.height, self.step, chroma=True, fixed_point=False)
        return np.ascontiguousarray((m.luma if plane == "luma" else m.chroma)[0])  # type: ignore[index]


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


def warp_yuv420_native(
    planes: Planes, maps: CoarseMaps, out: Planes | None = None, border: tuple[int, int, int] = (16, 128, 128)
) -> Planes:
    """:func:`~fwstab.warp.maps.warp_yuv420` with the native kernel (Y, then U and V in one pass)."""
    if out is None:
        cw, ch = (maps.width + 1) // 2, (maps.height + 1) // 2
        out = (
            np.empty((maps.height, maps.width), np.uint8),
            np.empty((ch, cw), np.uint8),
            np.empty((ch, cw), np.uint8),
        )
    y, u, v = planes
    warp_planes((y,), (out[0],), maps.luma, maps.step, (border[0],))
    warp_planes((u, v), (out[1], out[2]), maps.chroma, maps.step // 2, (border[1], border[2]))
    return out

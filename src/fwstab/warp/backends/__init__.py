"""Warp backends behind one interface (:class:`~fwstab.warp.backends.base.WarpBackend`): ``opencv`` (dense
maps + ``cv2.remap``) and ``native`` (the C kernel warping from the coarse grid), chosen by ``warp.kernel``.

``warp.kernel`` = ``native`` (an error when the kernel is not built), ``opencv``, or ``auto``: native when
built with its AVX2 path, else OpenCV (the scalar C path is slower than OpenCV's SIMD remap), with a note
saying so (:func:`resolve_kernel`, :func:`resolve_backend`).
"""

from __future__ import annotations

from fwstab.errors import InputError
from fwstab.warp.backends import native
from fwstab.warp.backends.base import VIDEO_BLACK, Planes, PreparedWarp, WarpBackend, prepare_stream
from fwstab.warp.backends.native import NativeBackend, isa
from fwstab.warp.backends.opencv import OpenCVBackend

KERNELS = ("auto", "native", "opencv")

__all__ = [
    "KERNELS",
    "VIDEO_BLACK",
    "NativeBackend",
    "OpenCVBackend",
    "Planes",
    "PreparedWarp",
    "WarpBackend",
    "isa",
    "prepare_stream",
    "resolve_backend",
    "resolve_kernel",
]


def resolve_kernel(name: str) -> tuple[str, str | None]:
    """``warp.kernel`` -> (``native`` | ``opencv``, a note for the user or None)."""
    name = str(name)
    if name not in KERNELS:
        raise InputError(None, f"warp.kernel must be one of {', '.join(KERNELS)}, got {name!r}")
    if name == "opencv":
        return "opencv", None
    if name == "native":
        if not native.available():
            raise InputError(
                None,
                "warp.kernel=native: the compiled kernel fwstab.warp._kernel is not built "
                f"({native.import_error()}); reinstall with a C compiler (pip install -e .) or use warp.kernel=opencv",
            )
        return "native", None
    if not native.available():
        return "opencv", "the native warp kernel is not built (no C compiler at install?): using OpenCV's remap"
    if native.isa() != "avx2":
        return "opencv", "this CPU has no AVX2 for the native warp kernel: using OpenCV's remap"
    return "native", None


def resolve_backend(name: str, *, fixed_point: bool = False, ring: int = 0) -> tuple[WarpBackend, str | None]:
    """``warp.kernel`` -> (the backend, a note for the user or None), as :func:`resolve_kernel`;
    ``fixed_point``, ``ring``: the OpenCV backend's options (:class:`OpenCVBackend`)."""
    kind, note = resolve_kernel(name)
    if kind == "native":
        return NativeBackend(), note
    return OpenCVBackend(fixed_point=fixed_point, ring=ring), note

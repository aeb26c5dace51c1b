"""One implementation of the geometry for numpy arrays and torch tensors.

The camera models, the quaternion functions, the gyro integration and the warp's map are written once against
the few operations below, which take numpy arrays (the classical stabilize path: no torch in the process) or
torch tensors (training: autograd, a device) and return the same kind. On tensors each helper is the torch call
the code made before it was shared, so the torch results are unchanged; numpy's elementwise arithmetic and
square roots round the same way, its transcendental functions (``sin``, ``atan2``, ...) may differ from torch's
in the last bit.

:func:`is_torch` looks at ``sys.modules`` only: torch is never imported here.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np


def is_torch(*xs: Any) -> bool:
    """Whether any of ``xs`` is a torch tensor (False while torch is not imported)."""
    torch = sys.modules.get("torch")
    return torch is not None and any(isinstance(x, torch.Tensor) for x in xs)


def namespace(*xs: Any) -> Any:
    """``torch`` when any of ``xs`` is a tensor, else ``numpy``."""
    return sys.modules["torch"] if is_torch(*xs) else np


def is_torch_dtype(dtype: Any) -> bool:
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(dtype, torch.dtype)


def norm(x: Any, axis: int = -1, keepdims: bool = False) -> Any:
    """Euclidean norm along ``axis``."""
    if is_torch(x):
        return x.norm(dim=axis, keepdim=keepdims)
    return np.sqrt(np.sum(x * x, axis=axis, keepdims=keepdims))


def clip(x: Any, lo: float | None = None, hi: float | None = None) -> Any:
    """``x`` clamped to ``[lo, hi]`` (None: unbounded on that side)."""
    if is_torch(x):
        return x.clamp(min=lo, max=hi)
    return np.clip(x, lo, hi)


def cat(xs: list[Any], axis: int = 0) -> Any:
    if is_torch(*xs):
        return sys.modules["torch"].cat(xs, dim=axis)
    return np.concatenate(xs, axis=axis)


def stack(xs: list[Any], axis: int = 0) -> Any:
    if is_torch(*xs):
        return sys.modules["torch"].stack(xs, dim=axis)
    return np.stack(xs, axis=axis)


def expand(x: Any, *shape: int) -> Any:
    """``x`` broadcast to ``shape`` (a view; ``-1`` keeps a dimension)."""
    if is_torch(x):
        return x.expand(*shape)
    shape = tuple(x.shape[i - len(shape) + x.ndim] if s == -1 else s for i, s in enumerate(shape))
    return np.broadcast_to(x, shape)


def swap_last(x: Any) -> Any:
    """The last two axes exchanged (a matrix transpose)."""
    return x.transpose(-1, -2) if is_torch(x) else np.swapaxes(x, -1, -2)


def as_float(x: Any, like: Any) -> Any:
    """``x`` (a number or array) as an array of ``like``'s kind and dtype (and device)."""
    if is_torch(like):
        return sys.modules["torch"].as_tensor(x, dtype=like.dtype, device=like.device)
    return np.asarray(x, dtype=like.dtype)


def to_int(x: Any) -> Any:
    """Integer (int64) indices of a float array."""
    return x.long() if is_torch(x) else x.astype(np.int64)


def rsqrt(x: Any) -> Any:
    return sys.modules["torch"].rsqrt(x) if is_torch(x) else 1.0 / np.sqrt(x)


def to_numpy(x: Any) -> np.ndarray:
    """A numpy array of ``x`` (a tensor is detached and moved to the CPU)."""
    if is_torch(x):
        return x.detach().cpu().numpy()
    return np.asarray(x)

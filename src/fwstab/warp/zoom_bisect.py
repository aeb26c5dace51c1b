"""The bisection of the adaptive zoom's per-frame requirement, shared by the whole-clip zoom
(:func:`fwstab.warp.zoom.required_zoom`) and the streamed one (:class:`fwstab.warp.zoom_stream.ZoomStream`):
one step, and the rule by which a frame stops early (its requirement can no longer be a running max)."""

from __future__ import annotations

import numpy as np


def bisect_step(lo: np.ndarray, hi: np.ndarray, idx: np.ndarray, feasible) -> None:
    """One bisection step of the frames ``idx`` in place: ``hi`` to the midpoint where it is feasible
    (``feasible(z, idx)``), else ``lo``."""
    mid = 0.5 * (lo[idx] + hi[idx])
    f = feasible(mid, idx)
    hi[idx] = np.where(f, mid, hi[idx])
    lo[idx] = np.where(f, lo[idx], mid)


def undecisive(settled: np.ndarray, value: np.ndarray, lo: np.ndarray, hi: np.ndarray, W: int) -> np.ndarray:
    """The frames whose bracket's upper end is at most every ``±W`` window's certain maximum (of the others'
    lower ends and settled values): no running max can see them any more (:func:`fwstab.warp.zoom.required_zoom`)."""
    low = np.where(settled, value, lo)
    upper = np.where(settled, value, hi)
    return upper <= running_extreme(running_extreme(low, W, np.max), W, np.min)


def running_extreme(x: np.ndarray, W: int, op=np.max) -> np.ndarray:
    """``op`` (``np.max`` / ``np.min``) of ``x[j - W .. j + W]`` for every ``j``, the edges clipped to the
    array (as edge padding)."""
    x = np.asarray(x, dtype=np.float64)
    if W <= 0 or len(x) == 0:
        return x.copy()
    return op(np.lib.stride_tricks.sliding_window_view(np.pad(x, W, mode="edge"), 2 * W + 1), axis=-1)

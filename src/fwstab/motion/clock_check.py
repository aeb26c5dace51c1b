"""A drifting or stepped IMU clock of the whole-flight sync (:mod:`fwstab.motion.clock_sync`) against the best
constant one, on all the windows' pairs.

The window fit chooses a clock's structure on per-window offsets. Where the flow sees only part of the rotation
(heavy compression, smoothed: 0.15-0.7x), a window's deepest cost minimum may lie in another basin (a periodic
motion's, a wing beat off), and two or three such windows make a drift or a step that no pair supports. So a
clock that is not constant is kept only when it explains the windows' band samples better than the best
constant by :data:`MIN_GAIN` nats (:func:`constant_gain`): both costs the trimmed mean (as
:func:`fwstab.motion.sync.estimate_offset`'s, 90 % kept) of ``|a g - r|²`` with the gyro's gain ``a`` fitted
per axis to the flow (``gain=True``), on the same samples, the log-likelihood gain ``1.5 w m log(cost_constant
/ cost_clock)`` (``m`` samples, ``w`` = :data:`~fwstab.motion.clock_search.EVIDENCE`). A false step on CRF 40
video costs 48-123 nats there; a true step or drift gains hundreds (docs/research/sync-degraded-video.md).
"""

from __future__ import annotations

import math

import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul
from fwstab.imu.clock import ClockModel
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import OrientationTrack
from fwstab.motion.clock_search import EVIDENCE, JUMP
from fwstab.motion.sync import SyncResult, estimate_offset, fitted_gain

#: a drifting or stepped clock must explain the samples better than the best constant by this many nats (as a
#: step must on its interval's pairs: :data:`~fwstab.motion.clock_search.JUMP`)
MIN_GAIN = JUMP


def _cost(track: OrientationTrack, u_a: np.ndarray, u_b: np.ndarray, rv: np.ndarray, keep: float = 0.9) -> float:
    """The trimmed mean of ``|a g - r|²`` (the gyro's rotations ``g`` between IMU times ``u_a`` and ``u_b``,
    scaled per axis by the fitted gain ``a``)."""
    g = quat_log(quat_mul(quat_conj(track.at(u_a, extrapolate=True)), track.at(u_b, extrapolate=True)))
    e2 = np.sort(((fitted_gain(g, rv) - rv) ** 2).sum(-1))
    return float(e2[: max(1, int(math.ceil(keep * len(e2))))].mean())


def constant_gain(
    imu: ImuData, s_a: np.ndarray, s_b: np.ndarray, rv: np.ndarray, model: ClockModel, search: tuple[float, float]
) -> tuple[float, SyncResult | None]:
    """``(nats, constant)``: how much better ``model`` explains the samples (video read-out times ``s_a``,
    ``s_b``, rotations ``rv``) than the best constant offset within ``search`` (the module docstring), and that
    constant's :func:`~fwstab.motion.sync.estimate_offset`; ``(inf, None)`` where no constant can be
    estimated (fewer than 5 samples covered)."""
    try:
        const = estimate_offset(imu, s_a, s_b, rv, search=search, gain=True)
    except InputError:
        return math.inf, None
    u_a, u_b = model.to_imu(s_a), model.to_imu(s_b)
    c_a, c_b = s_a - const.offset, s_b - const.offset
    lo, hi = float(imu.t[0]), float(imu.t[-1])
    ok = np.isfinite(rv).all(axis=1) & np.isfinite(u_a) & np.isfinite(u_b)
    for t in (u_a, u_b, c_a, c_b):
        ok &= (np.nan_to_num(t, nan=lo - 1.0) >= lo) & (np.nan_to_num(t, nan=hi + 1.0) <= hi)
    m = int(ok.sum())
    if m < 5:
        return math.inf, const
    track = OrientationTrack.from_imu(imu)
    one = _cost(track, c_a[ok], c_b[ok], rv[ok])
    clock = _cost(track, u_a[ok], u_b[ok], rv[ok])
    return 1.5 * EVIDENCE * m * math.log(max(one, 1e-300) / max(clock, 1e-300)), const

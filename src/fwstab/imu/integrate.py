"""Gyro integration to camera orientation, and orientation look-up at any time, per frame and per row.

``dq/dt = 0.5 q ⊗ (0, ω)`` with ``ω`` the body-frame (camera-frame) angular velocity. Between samples ``k``
and ``k + 1`` the rate is taken as the mean of the two samples (exact for a constant rate, second order
otherwise), so ``q_{k+1} = q_k ⊗ exp((ω_k + ω_{k+1}) / 2 · dt)``. The running product is computed as a
parallel prefix scan (log2(N) vectorised steps), in float64. Orientation between samples is slerp. numpy
throughout (:mod:`fwstab.geometry.quaternion` on arrays); :func:`cumulative_quat_product` also takes tensors.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fwstab.errors import InputError
from fwstab.geometry import xp
from fwstab.geometry.quaternion import (
    quat_canonical,
    quat_conj,
    quat_exp,
    quat_log,
    quat_mul,
    quat_normalize,
    quat_slerp,
)
from fwstab.geometry.rolling_shutter import row_times
from fwstab.imu.data import ImuData


def cumulative_quat_product(dq: Any) -> Any:
    """Prefix products ``dq_0 ⊗ dq_1 ⊗ ... ⊗ dq_i`` along dim 0 (Hillis-Steele scan; an array or a tensor)."""
    out = dq
    n = out.shape[0]
    k = 1
    while k < n:
        out = xp.cat([out[:k], quat_mul(out[:-k], out[k:])], axis=0)
        k *= 2
    return quat_normalize(out)


def integrate_gyro(t: np.ndarray, gyro: np.ndarray, q0: np.ndarray | None = None) -> np.ndarray:
    """Orientations ``(N, 4)`` at the sample times ``t`` (``(N,)``) from body rates ``gyro`` (``(N, 3)``,
    rad/s), starting at ``q0`` (default identity) at ``t[0]``."""
    t = np.asarray(t, dtype=np.float64)
    w = np.asarray(gyro, dtype=np.float64)
    dt = np.diff(t)
    steps = quat_exp(0.5 * (w[1:] + w[:-1]) * dt[:, None])
    start = np.array([1.0, 0.0, 0.0, 0.0]) if q0 is None else np.asarray(q0, dtype=np.float64)
    return cumulative_quat_product(np.concatenate([start[None], steps], axis=0))


@dataclass(frozen=True)
class OrientationTrack:
    """Camera orientations ``q`` (``(N, 4)``, camera-to-world) at increasing times ``t`` (``(N,)``, video
    clock); :meth:`at` interpolates by slerp."""

    t: np.ndarray
    q: np.ndarray

    @classmethod
    def from_imu(cls, imu: ImuData, time_offset: float = 0.0, q0: np.ndarray | None = None) -> OrientationTrack:
        """Integrate an IMU already in camera axes; ``time_offset`` moves its clock onto the video's
        (``t_video = t_imu + time_offset``)."""
        return cls(imu.t + float(time_offset), integrate_gyro(imu.t, imu.gyro, q0))

    @property
    def t_range(self) -> tuple[float, float]:
        return float(self.t[0]), float(self.t[-1])

    def at(self, times: np.ndarray | float, extrapolate: bool = False) -> np.ndarray:
        """Orientation ``(..., 4)`` at ``times`` (``(...,)``). Outside the track: ``InputError`` unless
        ``extrapolate`` (then the end orientations are held)."""
        times = np.asarray(times, dtype=np.float64)
        lo, hi = self.t_range
        if not extrapolate and times.size and (times.min() < lo - 1e-9 or times.max() > hi + 1e-9):
            raise InputError(
                None,
                f"orientation requested on [{times.min():.4f}, {times.max():.4f}] s, "
                f"track covers [{lo:.4f}, {hi:.4f}] s",
            )
        flat = np.clip(times.reshape(-1), lo, hi)
        k = np.clip(np.searchsorted(self.t, flat, side="right") - 1, 0, len(self.t) - 2)
        span = self.t[k + 1] - self.t[k]
        a = (flat - self.t[k]) / span
        out = quat_slerp(self.q[k], self.q[k + 1], a)
        return quat_canonical(out).reshape(*times.shape, 4)

    def per_frame_rows(
        self, t_start: np.ndarray, height: int, readout: float, rows: np.ndarray | None = None, **kw
    ) -> np.ndarray:
        """Orientations ``(N, R, 4)`` of rows ``rows`` (default: all) of frames starting at ``t_start``
        (``(N,)``), with rolling-shutter ``readout`` seconds (SPEC 2)."""
        return self.at(row_times(t_start, height, readout, rows), **kw)

    def angular_velocity(self) -> np.ndarray:
        """Body-frame rates ``(N-1, 3)`` between consecutive samples (at the interval midpoints)."""
        rel = quat_mul(quat_conj(self.q[:-1]), self.q[1:])
        return quat_log(rel) / np.diff(self.t)[:, None]

    def relative_to(self, other: OrientationTrack) -> np.ndarray:
        """``other^-1 ⊗ self`` at this track's times (both on the same clock)."""
        return quat_mul(quat_conj(other.at(self.t, extrapolate=True)), self.q)

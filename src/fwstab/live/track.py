"""The live real camera: the gyro integrated as its samples arrive, looked up per frame and per row.

:class:`LiveTrack` takes the buffer's samples in time order (:meth:`~fwstab.live.imu.ImuBuffer.take_until`) and
appends their integral (:func:`fwstab.imu.integrate.integrate_gyro`, continued from the last orientation: the
same steps as the whole-log integral, so a replayed log gives the offline track up to rounding). A frame's
rows are looked up on the video clock through the current offset (``t_video = t_imu + offset``), as
:meth:`fwstab.data.source.Source.track` does. Rows beyond the last sample (the IMU late or stopped) take the
last orientation, *held*: the frame is counted. Samples older than ``keep_s`` before the oldest time still
asked for are dropped (bounded memory); the recent rates stay available for the sync (:meth:`recent`).
"""

from __future__ import annotations

import numpy as np

from fwstab.geometry.rolling_shutter import mid_row_time, row_times
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import OrientationTrack, integrate_gyro
from fwstab.live.imu import ImuBuffer


class LiveTrack:
    def __init__(self, buffer: ImuBuffer, keep_s: float = 12.0) -> None:
        self.buffer, self.keep_s = buffer, float(keep_s)
        self.t = np.empty(0)
        self.q = np.empty((0, 4))
        self.g = np.empty((0, 3))
        self.a = np.empty((0, 3))  # accelerations (zeros where the feed has none)
        self.held = 0  # frames computed with a held orientation

    @property
    def last(self) -> float:
        return float(self.t[-1]) if len(self.t) else -np.inf

    def extend_to(self, t_imu: float) -> None:
        """Integrate the pending samples up to the first at or after ``t_imu`` (IMU clock)."""
        ts, g, a = self.buffer.take_until(t_imu, accel=True)
        if not len(ts):
            return
        if not len(self.t):
            q = integrate_gyro(ts, g)
        else:
            q = integrate_gyro(np.r_[self.t[-1], ts], np.vstack([self.g[-1:], g]), self.q[-1])[1:]
        self.t, self.q, self.g = np.r_[self.t, ts], np.vstack([self.q, q]), np.vstack([self.g, g])
        self.a = np.vstack([self.a, a])

    def prune(self, t_imu: float) -> None:
        """Forget the samples before ``t_imu - keep_s`` (keeping two at least)."""
        k = int(np.searchsorted(self.t, t_imu - self.keep_s)) - 1
        if k > 0 and len(self.t) - k >= 2:
            self.t, self.q, self.g, self.a = self.t[k:], self.q[k:], self.g[k:], self.a[k:]

    def frame(
        self, t_start: float, height: int, readout: float, rows: np.ndarray, offset: float
    ) -> tuple[float, np.ndarray, np.ndarray, bool]:
        """``(t_mid, q_mid (4,), q_rows (R, 4), held)`` of a frame starting at ``t_start`` (video clock)."""
        t_mid = float(mid_row_time(t_start, height, readout))
        times = np.r_[t_mid, row_times(t_start, height, readout, rows)]
        if len(self.t) < 2:
            q0 = self.q[0] if len(self.t) else np.array([1.0, 0.0, 0.0, 0.0])
            q = np.tile(q0, (len(times), 1))
            held = True
        else:
            track = OrientationTrack(self.t + float(offset), self.q)
            lo, hi = track.t_range
            held = bool(times.max() > hi + 1e-9 or times.min() < lo - 1e-9)
            q = track.at(times, extrapolate=True)
        self.held += held
        return t_mid, q[0], q[1:], held

    def at(self, times: np.ndarray, offset: float) -> np.ndarray:
        """The real camera ``(..., 4)`` at ``times`` (video clock; the ends held), as :meth:`frame` looks it up."""
        if len(self.t) < 2:
            q0 = self.q[0] if len(self.t) else np.array([1.0, 0.0, 0.0, 0.0])
            return np.broadcast_to(q0, (*np.shape(times), 4)).copy()
        return OrientationTrack(self.t + float(offset), self.q).at(np.asarray(times, float), extrapolate=True)

    def samples(self, times: np.ndarray, offset: float) -> np.ndarray:
        """``(..., 6)`` float32: the gyro and accelerometer linearly interpolated at ``times`` (video clock; the
        ends held), as the network's windows resample the log (:class:`~fwstab.training.windows.ClipWindows`)."""
        times = np.asarray(times, dtype=np.float64)
        if not len(self.t):
            return np.zeros((*times.shape, 6), np.float32)
        t = self.t + float(offset)
        lo = max(0, int(np.searchsorted(t, times.min(), side="right")) - 1)  # the bracketing samples only
        hi = int(np.searchsorted(t, times.max(), side="left")) + 1
        t, sig = t[lo:hi], np.concatenate([self.g[lo:hi], self.a[lo:hi]], axis=1)
        return np.stack([np.interp(times, t, sig[:, j]) for j in range(6)], axis=-1).astype(np.float32)

    def recent(self, t0: float, t1: float) -> ImuData | None:
        """The camera-axes rates on ``[t0, t1]`` (IMU clock), None when fewer than 2 samples are there."""
        m = (self.t >= t0) & (self.t <= t1)
        return ImuData(self.t[m], self.g[m]) if m.sum() >= 2 else None

"""The live real camera: the gyro integrated as its samples arrive, looked up per frame and per row.

:class:`LiveTrack` takes the buffer's samples in time order (:meth:`~fwstab.live.imu.ImuBuffer.take_until`) and
appends their integral (:func:`fwstab.imu.integrate.integrate_gyro`, continued from the last orientation: the
same steps as the whole-log integral, so a replayed log gives the offline track up to rounding). A frame's
rows are looked up on the video clock through the current offset (``t_video = t_imu + offset``), as
:meth:`fwstab.data.source.Source.track` does. Rows beyond the last sample (the IMU late or stopped) take the
last orientation, *held*: the frame is counted. Samples older than ``keep_s`` before the oldest time still
asked for are dropped (bounded memory); the recent rates stay available for the sync (:meth:`recent`).

**Bridged gaps** (``gap_s`` set: :mod:`fwstab.live.bridge`): a step between samples over ``gap_s`` is not
integrated across; the samples after it wait (:meth:`extend_to`) while the frames inside the gap get their
orientation from :meth:`bridge` (a frame pair's flow rotation as a constant rate from the track's end, its
knots marked *bridged*). Once the knots reach the first sample after the gap, the gyro's integral goes on from
the bridged orientation there (the gyro's integral across the gap replaced by the flow's): the track has no
jump. A frame that cannot be bridged is held; the track then goes on across the gap by the rate interpolation
(:meth:`settle`). Samples that arrive late but without a gap replace the bridged knots after the last sample.

**The stream's first frames held** (their IMU late, and no frame before them to bridge from): the first frame
the IMU then covers re-anchors the track (a change of its world frame) so that the last of them keeps its held
orientation. The path, which starts from the first frame, then sees the whole log's motion in one other world
frame instead of a step after a stale start (which it would take ~0.25 s to forget).

**Orientation pending** (the buffer's ``orientation`` None: ``orientation=auto``): the samples are kept in the
IMU's own axes (:meth:`recent` gives them so to the sync's orientation search) and each frame's real camera is
the identity (a still camera for the path: the output is the unstabilized frame at the fixed zoom), counted
in :attr:`pending`; :meth:`samples` gives zeros. Once the buffer's orientation is set, :meth:`extend_to` maps the
kept samples to the camera's axes and integrates them again, and the next :meth:`frame` re-anchors the track so
that the last pending frame's mid row is the identity: the frames after it continue from there (no jump).
"""

from __future__ import annotations

import numpy as np

from fwstab.geometry.quaternion import quat_exp, quat_mul
from fwstab.geometry.rolling_shutter import mid_row_time, row_times
from fwstab.geometry.rotations import qconj, qmul
from fwstab.imu.axes import apply_orientation
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import OrientationTrack, integrate_gyro
from fwstab.live.imu import ImuBuffer


class LiveTrack:
    def __init__(self, buffer: ImuBuffer, keep_s: float = 12.0, gap_s: float | None = None) -> None:
        self.buffer, self.keep_s = buffer, float(keep_s)
        self.gap_s = None if gap_s is None else float(gap_s)
        self.t = np.empty(0)
        self.q = np.empty((0, 4))
        self.g = np.empty((0, 3))
        self.a = np.empty((0, 3))  # accelerations (zeros where the feed has none)
        self.bridged = np.empty(0, bool)  # the knots from the flow (gap_s set)
        self.held = 0  # frames computed with a held orientation
        self.t_real = -np.inf  # the last gyro sample integrated
        self._after: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # the samples after a gap, waiting
        self.orientation = buffer.orientation  # the axes of the kept samples (None: the IMU's own, pending)
        self.pending = 0  # frames given the identity while the orientation was pending
        self._last_pending: float | None = None  # the last pending frame's mid row (video clock)
        self._reanchor = False
        self._covered = False  # a frame was covered by the IMU
        self._start_held: tuple[float, np.ndarray] | None = None  # the last of the first frames held: (t_mid, q)

    @property
    def orientation_pending(self) -> bool:
        return self.orientation is None

    def _axes(self, v: np.ndarray) -> np.ndarray:
        return v if self.orientation in (None, "XYZ") else apply_orientation(v, self.orientation)

    def _switch(self, orientation: str) -> None:
        """The buffer's orientation is known now: the kept samples mapped to the camera's axes, integrated again
        (the frames while pending were not bridged: every kept knot is the gyro's), re-anchored at the next frame."""
        self.orientation = orientation
        self.g, self.a = self._axes(self.g), self._axes(self.a)
        if self._after is not None:
            ts, g, a = self._after
            self._after = (ts, self._axes(g), self._axes(a))
        if len(self.t):
            self.q = integrate_gyro(self.t, self.g)
        self._reanchor = self._last_pending is not None

    @property
    def last(self) -> float:
        return float(self.t[-1]) if len(self.t) else -np.inf

    @property
    def waiting(self) -> float | None:
        """The first sample after a gap, waiting for the bridge to reach it (IMU clock); None: none waits."""
        return None if self._after is None else float(self._after[0][0])

    def extend_to(self, t_imu: float) -> None:
        """Integrate the pending samples up to the first at or after ``t_imu`` (IMU clock)."""
        o = self.buffer.orientation
        if o is not None and self.orientation is None:
            self._switch(o)
        ts, g, a = self.buffer.take_until(t_imu, accel=True, raw=True)
        if not len(ts):
            return
        g, a = self._axes(g), self._axes(a)
        if self.gap_s is None:
            self._append(ts, g, a)
            return
        if self._after is not None:
            self._after = tuple(
                np.r_[x, y] if x.ndim == 1 else np.vstack([x, y]) for x, y in zip(self._after, (ts, g, a), strict=True)
            )
            self._resume()
            return
        steps = np.diff(np.r_[self.t_real if len(self.t) else ts[0], ts])
        k = int(np.argmax(steps > self.gap_s)) if (steps > self.gap_s).any() else len(ts)
        if k:
            self._cut(self.t_real)  # the gyro replaces the knots bridged after its last sample
            self._append(ts[:k], g[:k], a[:k])
        if k < len(ts):
            self._after = (ts[k:], g[k:], a[k:])
            self._resume()

    def _append(self, ts: np.ndarray, g: np.ndarray, a: np.ndarray, q0: np.ndarray | None = None) -> None:
        if q0 is not None:
            q = integrate_gyro(ts, g, q0)
        elif not len(self.t):
            q = integrate_gyro(ts, g)
        else:
            q = integrate_gyro(np.r_[self.t[-1], ts], np.vstack([self.g[-1:], g]), self.q[-1])[1:]
        self.t, self.q, self.g = np.r_[self.t, ts], np.vstack([self.q, q]), np.vstack([self.g, g])
        self.a = np.vstack([self.a, a])
        self.bridged = np.r_[self.bridged, np.zeros(len(ts), bool)]
        self.t_real = float(ts[-1])

    def _cut(self, t_imu: float) -> None:
        """Drop the (bridged) knots after ``t_imu``."""
        k = int(np.searchsorted(self.t, t_imu + 1e-9))
        self.t, self.q, self.g, self.a, self.bridged = (x[:k] for x in (self.t, self.q, self.g, self.a, self.bridged))

    def _resume(self) -> None:
        """The waiting samples integrated from the bridged orientation at the first, once the knots reach it."""
        if self._after is not None and self.last >= self._after[0][0] - 1e-9:
            t1 = float(self._after[0][0])
            q0 = self._at(np.array([t1]))[0]
            self._cut(t1 - 1e-6)
            self._release(q0)

    def settle(self, t_imu: float) -> None:
        """A frame up to ``t_imu`` that could not be bridged: past the first sample after the gap, the track goes
        on across the gap by the integrator's rate interpolation (the frames inside held)."""
        if self._after is not None and t_imu >= self._after[0][0]:
            self._release(None)

    def _release(self, q0: np.ndarray | None) -> None:
        """Integrate the waiting samples up to the next gap among them (from ``q0`` at the first, or on from the
        track's end)."""
        ts, g, a = self._after
        self._after = None
        big = np.flatnonzero(np.diff(ts) > self.gap_s)
        k = int(big[0]) + 1 if len(big) else len(ts)
        self._append(ts[:k], g[:k], a[:k], q0)
        if k < len(ts):
            self._after = (ts[k:], g[k:], a[k:])

    def bridge(self, s_a: float, s_b: float, rotvec: np.ndarray, t_end: float) -> None:
        """Continue the track to ``t_end`` (IMU clock) with the rotation ``rotvec`` (body frame) between the
        times ``s_a < s_b`` (a frame pair's flow: :mod:`fwstab.live.bridge`) as a constant rate: the orientation
        at ``s_b`` is the track's at ``s_a`` composed with it (the knots bridged after ``s_a`` replaced; before
        the last gyro sample, from there; beyond the track's end, the orientation held up to ``s_a``); no
        further than the first sample after a gap, from which the gyro's integral then goes on."""
        if len(self.t) < 2:
            return
        w = np.asarray(rotvec, float) / max(s_b - s_a, 1e-6)
        t0 = max(s_a, self.t_real)
        q0 = self._at(np.array([t0]))[0]
        self._cut(t0)
        stop = self.waiting if self.waiting is not None else np.inf
        times = np.unique(np.r_[t0, s_b, t_end].clip(None, stop))
        times = times[times > self.last + 1e-9]
        if not len(times):
            return
        q = quat_mul(q0[None], quat_exp((times - t0)[:, None] * w[None]))
        n = len(times)
        self.t, self.q = np.r_[self.t, times], np.vstack([self.q, q])
        self.g, self.a = np.vstack([self.g, np.tile(w, (n, 1))]), np.vstack([self.a, np.tile(self.a[-1], (n, 1))])
        self.bridged = np.r_[self.bridged, np.ones(n, bool)]
        self._resume()

    def _at(self, t_imu: np.ndarray) -> np.ndarray:
        return OrientationTrack(self.t, self.q).at(t_imu, extrapolate=True)

    def prune(self, t_imu: float) -> None:
        """Forget the samples before ``t_imu - keep_s`` (keeping two at least)."""
        k = int(np.searchsorted(self.t, t_imu - self.keep_s)) - 1
        if k > 0 and len(self.t) - k >= 2:
            self.t, self.q, self.g, self.a, self.bridged = (
                x[k:] for x in (self.t, self.q, self.g, self.a, self.bridged)
            )

    def frame(
        self, t_start: float, height: int, readout: float, rows: np.ndarray, offset: float
    ) -> tuple[float, np.ndarray, np.ndarray, bool]:
        """``(t_mid, q_mid (4,), q_rows (R, 4), held)`` of a frame starting at ``t_start`` (video clock)."""
        t_mid = float(mid_row_time(t_start, height, readout))
        times = np.r_[t_mid, row_times(t_start, height, readout, rows)]
        if self.orientation is None:  # pending: a still camera
            self.pending += 1
            self._last_pending = t_mid
            return t_mid, np.array([1.0, 0.0, 0.0, 0.0]), np.tile([1.0, 0.0, 0.0, 0.0], (len(rows), 1)), False
        if self._reanchor and len(self.t) >= 2:  # the last pending frame's mid row is the identity
            self._reanchor = False
            self._anchor(self._last_pending, np.array([1.0, 0.0, 0.0, 0.0]), offset)
        lo, hi = (self.t[0] + float(offset), self.t[-1] + float(offset)) if len(self.t) >= 2 else (np.inf, -np.inf)
        held = bool(times.max() > hi + 1e-9 or times.min() < lo - 1e-9)
        if not held and self._start_held is not None:  # the stream's first frames were held: continue from them
            self._anchor(*self._start_held, offset)
            self._start_held = None
        if len(self.t) < 2:
            q0 = self.q[0] if len(self.t) else np.array([1.0, 0.0, 0.0, 0.0])
            q = np.tile(q0, (len(times), 1))
        else:
            q = OrientationTrack(self.t + float(offset), self.q).at(times, extrapolate=True)
        if held and not self._covered:
            self._start_held = (t_mid, q[0].copy())
        self._covered |= not held
        self.held += held
        return t_mid, q[0], q[1:], held

    def _anchor(self, t_video: float, q_target: np.ndarray, offset: float) -> None:
        """Rotate the whole track (a change of its world frame) so that its orientation at ``t_video`` (video
        clock) is ``q_target``."""
        q0 = self._at(np.array([t_video - float(offset)]))[0]
        self.q = qmul(qmul(q_target, qconj(q0))[None], self.q)

    def at(self, times: np.ndarray, offset: float) -> np.ndarray:
        """The real camera ``(..., 4)`` at ``times`` (video clock; the ends held), as :meth:`frame` looks it up."""
        if len(self.t) < 2 or self.orientation is None:
            q0 = self.q[0] if len(self.t) and self.orientation is not None else np.array([1.0, 0.0, 0.0, 0.0])
            return np.broadcast_to(q0, (*np.shape(times), 4)).copy()
        return OrientationTrack(self.t + float(offset), self.q).at(np.asarray(times, float), extrapolate=True)

    def samples(self, times: np.ndarray, offset: float) -> np.ndarray:
        """``(..., 6)`` float32: the gyro and accelerometer linearly interpolated at ``times`` (video clock; the
        ends held), as the network's windows resample the log (:class:`~fwstab.training.windows.ClipWindows`);
        zeros while the orientation is pending."""
        times = np.asarray(times, dtype=np.float64)
        if not len(self.t) or self.orientation is None:
            return np.zeros((*times.shape, 6), np.float32)
        t = self.t + float(offset)
        lo = max(0, int(np.searchsorted(t, times.min(), side="right")) - 1)  # the bracketing samples only
        hi = int(np.searchsorted(t, times.max(), side="left")) + 1
        t, sig = t[lo:hi], np.concatenate([self.g[lo:hi], self.a[lo:hi]], axis=1)
        return np.stack([np.interp(times, t, sig[:, j]) for j in range(6)], axis=-1).astype(np.float32)

    def recent(self, t0: float, t1: float) -> ImuData | None:
        """The camera-axes rates on ``[t0, t1]`` (IMU clock; the gyro's, not the bridged knots; the IMU's own
        axes while the orientation is pending), None when fewer than 2 samples are there."""
        m = (self.t >= t0) & (self.t <= t1) & ~self.bridged
        return ImuData(self.t[m], self.g[m]) if m.sum() >= 2 else None

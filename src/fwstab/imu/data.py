"""IMU samples and their validation.

An :class:`ImuData` holds time-stamped gyro (rad/s, body = camera frame once the orientation string is
applied) and optional accelerometer (m/s^2, specific force) samples. ``t`` is float64 seconds; for a clip's
``imu.csv`` it is on the video clock up to the clip's ``time_offset`` (``t_video = t + time_offset``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from os import PathLike

import numpy as np

from fwstab.errors import InputError
from fwstab.imu.axes import apply_orientation

# Plausibility limits: beyond them a log has the wrong units or is corrupt, not a flight.
MAX_GYRO = 100.0  # rad/s (~5700 deg/s; FPV rates top out near 2000 deg/s)
MAX_ACCEL = 2000.0  # m/s^2 (~200 g)
MIN_RATE_HZ, MAX_RATE_HZ = 20.0, 50_000.0  # median sample rate


@dataclass(frozen=True)
class ImuData:
    t: np.ndarray  # (N,) float64 seconds
    gyro: np.ndarray  # (N, 3) rad/s
    accel: np.ndarray | None = None  # (N, 3) m/s^2 or None

    def __post_init__(self) -> None:
        object.__setattr__(self, "t", np.asarray(self.t, dtype=np.float64))
        object.__setattr__(self, "gyro", np.asarray(self.gyro, dtype=np.float64))
        if self.accel is not None:
            object.__setattr__(self, "accel", np.asarray(self.accel, dtype=np.float64))

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def rate_hz(self) -> float:
        """Median sample rate."""
        return float(1.0 / np.median(np.diff(self.t))) if len(self) > 1 else float("nan")

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self) else 0.0

    def shifted(self, offset: float) -> ImuData:
        """Timestamps plus ``offset`` seconds."""
        return replace(self, t=self.t + float(offset))

    def oriented(self, orientation: str) -> ImuData:
        """Axes mapped to the camera frame by a Gyroflow orientation string (see :mod:`fwstab.imu.axes`)."""
        acc = None if self.accel is None else apply_orientation(self.accel, orientation)
        return replace(self, gyro=apply_orientation(self.gyro, orientation), accel=acc)

    def padded_to(self, t0: float, t1: float) -> ImuData:
        """Samples extended to cover ``[t0, t1]`` by holding the first/last reading (for the few ms a log may
        miss at the ends; see :meth:`check_covers`)."""
        t, g, a = self.t, self.gyro, self.accel
        if t0 < t[0]:
            t, g = np.r_[t0, t], np.vstack([g[:1], g])
            a = None if a is None else np.vstack([a[:1], a])
        if t1 > t[-1]:
            t, g = np.r_[t, t1], np.vstack([g, g[-1:]])
            a = None if a is None else np.vstack([a, a[-1:]])
        return ImuData(t, g, a)

    def held_to(self, t0: float, t1: float) -> ImuData:
        """Samples extended to cover ``[t0, t1]`` with the camera *held still* beyond the ends (zero rate:
        the edge orientation is kept), for bridging a log that misses a few frames at either end."""
        t, g, a = self.t, self.gyro, self.accel
        eps = 1e-6
        if t0 < t[0] - eps:
            t = np.r_[t0, t[0] - eps, t]
            g = np.vstack([np.zeros((2, 3)), g])
            a = None if a is None else np.vstack([a[:1], a[:1], a])
        if t1 > t[-1] + eps:
            t = np.r_[t, t[-1] + eps, t1]
            g = np.vstack([g, np.zeros((2, 3))])
            a = None if a is None else np.vstack([a, a[-1:], a[-1:]])
        return ImuData(t, g, a)

    def slice(self, t0: float, t1: float) -> ImuData:
        m = (self.t >= t0) & (self.t <= t1)
        return ImuData(self.t[m], self.gyro[m], None if self.accel is None else self.accel[m])

    def validate(self, path: str | PathLike[str] | None = None, min_samples: int = 2) -> ImuData:
        """Raise :class:`InputError` naming ``path`` on empty, NaN, non-monotonic or duplicate data."""
        n = len(self)
        if n == 0:
            raise InputError(path, "IMU log is empty (no samples)")
        if n < min_samples:
            raise InputError(path, f"IMU log has {n} sample(s), need at least {min_samples}")
        if self.gyro.shape != (n, 3):
            raise InputError(path, f"gyro must be N x 3, got {self.gyro.shape}")
        if self.accel is not None and self.accel.shape != (n, 3):
            raise InputError(path, f"accelerometer must be N x 3, got {self.accel.shape}")
        cols = [self.t[:, None], self.gyro] + ([] if self.accel is None else [self.accel])
        bad = ~np.isfinite(np.concatenate(cols, axis=1)).all(axis=1)
        if bad.any():
            rows = np.flatnonzero(bad)
            raise InputError(
                path,
                f"{rows.size} IMU row(s) with NaN/inf values, first at sample {rows[0]} (t={self.t[rows[0]]})",
            )
        big = np.abs(self.gyro).max(axis=1) > MAX_GYRO
        if big.any():
            k = int(np.flatnonzero(big)[0])
            raise InputError(
                path,
                f"gyro beyond {MAX_GYRO:g} rad/s at sample {k} ({np.abs(self.gyro[k]).max():.3g} rad/s): "
                "wrong units or scale (rad/s expected)?",
            )
        if self.accel is not None:
            big = np.abs(self.accel).max(axis=1) > MAX_ACCEL
            if big.any():
                k = int(np.flatnonzero(big)[0])
                raise InputError(
                    path,
                    f"accelerometer beyond {MAX_ACCEL:g} m/s^2 at sample {k}: wrong units or scale (m/s^2 expected)?",
                )
        dt = np.diff(self.t)
        if (dt == 0).any():
            k = int(np.flatnonzero(dt == 0)[0])
            raise InputError(path, f"duplicate IMU timestamp {float(self.t[k])!r} at samples {k} and {k + 1}")
        if (dt < 0).any():
            k = int(np.flatnonzero(dt < 0)[0])
            raise InputError(
                path,
                f"IMU timestamps are not increasing: sample {k + 1} (t={self.t[k + 1]}) < sample {k} (t={self.t[k]})",
            )
        if n >= 2:
            rate = 1.0 / float(np.median(dt))
            if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
                raise InputError(
                    path,
                    f"timestamps imply a {rate:.3g} Hz IMU (expected {MIN_RATE_HZ:g} Hz to {MAX_RATE_HZ / 1e3:g} kHz): "
                    "wrong time units or scale (seconds expected)?",
                )
        return self

    def check_covers(
        self, t0: float, t1: float, path: str | PathLike[str] | None = None, tolerance: float | None = None
    ) -> None:
        """Raise :class:`InputError` unless the samples span ``[t0, t1]`` up to ``tolerance`` seconds at each
        end (default: two sample periods, what a log that starts with the video typically misses)."""
        tol = 2.0 / self.rate_hz if tolerance is None and len(self) > 1 else float(tolerance or 0.0)
        if len(self) == 0 or self.t[0] > t0 + tol or self.t[-1] < t1 - tol:
            span = f"[{self.t[0]:.3f}, {self.t[-1]:.3f}] s" if len(self) else "nothing"
            raise InputError(path, f"IMU log covers {span} but the video needs [{t0:.3f}, {t1:.3f}] s")

"""The IMU clock against the video clock: ``t_video = t_imu + offset(t_imu)``, piecewise linear.

A log's clock drifts (a crystal a few hundred ppm off: 20-30 ms per minute on flight controllers) and, where
loop-recorded files were joined, steps. :class:`ClockModel` holds one drift ``d`` (s/s, shared by every
segment) and segments separated by steps at IMU times ``steps[0] < steps[1] < ...``; segment ``j`` (IMU times
``steps[j - 1] <= t < steps[j]``) has its own offset ``offsets[j]`` at the reference time ``t_ref``:

    offset(t) = offsets[j] + d (t - t_ref)        (seconds; t on the IMU clock)

so step ``j`` changes the offset by ``offsets[j + 1] - offsets[j]`` seconds. ``t_ref`` (IMU clock) keeps the
numbers small for logs stamped on epoch or boot time. A step of size ``> 0`` means the log lost time: video
time ``[to_video(step-), to_video(step+))`` is measured by no sample (a gap); a step ``< 0`` means the log
measures a stretch of video time twice (joined logs that overlap).

:func:`to_video_clock` moves an :class:`~fwstab.imu.data.ImuData` onto the video clock (after it a caller uses
a time offset of 0). Where a negative step makes two stretches of the log cover the same video time, the
**earlier** stretch is kept whole and the later one's samples are dropped until their video time passes the
last kept sample's, so timestamps stay strictly increasing. A positive step stays a gap in the samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from fwstab.errors import InputError
from fwstab.imu.data import ImuData


@dataclass(frozen=True)
class ClockModel:
    """``t_video = t_imu + offset(t_imu)`` (see the module docstring). ``offsets`` (s) has one entry per
    segment, ``steps`` (IMU clock s, increasing) one fewer; ``drift`` is dimensionless (ppm * 1e-6)."""

    offsets: tuple[float, ...] = (0.0,)
    drift: float = 0.0
    steps: tuple[float, ...] = ()
    t_ref: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "offsets", tuple(float(v) for v in np.atleast_1d(self.offsets)))
        object.__setattr__(self, "steps", tuple(float(v) for v in np.atleast_1d(self.steps)))
        object.__setattr__(self, "drift", float(self.drift))
        object.__setattr__(self, "t_ref", float(self.t_ref))
        vals = (*self.offsets, *self.steps, self.drift, self.t_ref)
        if len(self.offsets) != len(self.steps) + 1:
            raise ValueError(f"a clock model needs one offset more than steps, got {len(self.offsets)} offsets")
        if not all(math.isfinite(v) for v in vals):
            raise ValueError("a clock model's numbers must be finite")
        if any(b <= a for a, b in zip(self.steps, self.steps[1:], strict=False)):
            raise ValueError(f"clock steps must be at increasing IMU times, got {list(self.steps)}")
        if not abs(self.drift) < 0.1:
            raise ValueError(f"clock drift {self.drift:g} s/s is not a clock's (|drift| < 0.1)")

    @classmethod
    def constant(cls, offset: float, t_ref: float = 0.0) -> ClockModel:
        """``t_video = t_imu + offset`` (the single offset of ``meta.time_offset``)."""
        return cls((float(offset),), 0.0, (), t_ref)

    @property
    def is_constant(self) -> bool:
        return self.drift == 0.0 and not self.steps

    @property
    def step_sizes(self) -> np.ndarray:
        """Offset change at each step (s): ``> 0`` leaves a gap in video time, ``< 0`` an overlap."""
        return np.diff(np.asarray(self.offsets))

    def segment(self, t_imu: np.ndarray | float) -> np.ndarray:
        """Segment index of each IMU time (a step's own time belongs to the segment after it)."""
        return np.searchsorted(np.asarray(self.steps), np.asarray(t_imu, dtype=np.float64), side="right")

    def offset(self, t_imu: np.ndarray | float) -> np.ndarray:
        """``offset(t_imu)`` (s)."""
        t = np.asarray(t_imu, dtype=np.float64)
        return np.asarray(self.offsets)[self.segment(t)] + self.drift * (t - self.t_ref)

    def to_video(self, t_imu: np.ndarray | float) -> np.ndarray:
        """``t_imu + offset(t_imu)``: the video time each IMU time measures."""
        t = np.asarray(t_imu, dtype=np.float64)
        return t + self.offset(t)

    def domains(self) -> list[tuple[float, float]]:
        """Per segment, the video times ``[lo, hi)`` it provides after :func:`to_video_clock` (the earlier
        stretch kept where two overlap; ``lo >= hi``: a segment wholly inside an earlier one's)."""
        edges = [-math.inf, *self.steps, math.inf]
        out, reach = [], -math.inf
        for j in range(len(self.offsets)):
            lo = self._video_on(j, edges[j])
            hi = self._video_on(j, edges[j + 1])
            out.append((max(lo, reach), hi))
            reach = max(reach, hi)
        return out

    def _video_on(self, j: int, t: float) -> float:
        if math.isinf(t):
            return t
        return t + self.offsets[j] + self.drift * (t - self.t_ref)

    def to_imu(self, t_video: np.ndarray | float) -> np.ndarray:
        """The IMU time whose sample :func:`to_video_clock` puts at each video time (NaN in a gap a positive
        step leaves): the inverse of :meth:`to_video` on the kept stretches."""
        tv = np.asarray(t_video, dtype=np.float64)
        out = np.full(tv.shape, np.nan)
        for j, (lo, hi) in enumerate(self.domains()):
            m = (tv >= lo) & (tv < hi)
            out[m] = (tv[m] - self.offsets[j] + self.drift * self.t_ref) / (1.0 + self.drift)
        return out

    def to_dict(self) -> dict[str, Any]:
        """The compact form for ``meta.yaml`` / npz: plain floats and lists (``drift_ppm`` in ppm)."""
        return {
            "offsets_s": [float(v) for v in self.offsets],
            "drift_ppm": float(self.drift * 1e6),
            "steps_t_imu": [float(v) for v in self.steps],
            "t_ref": float(self.t_ref),
        }

    @classmethod
    def from_dict(cls, d: Any, where: Any = None) -> ClockModel:
        """:meth:`to_dict`'s form (lists or arrays); a malformed one raises :class:`InputError` naming ``where``."""
        if not isinstance(d, dict) or "offsets_s" not in d:
            raise InputError(where, f"clock must be a mapping of offsets_s, drift_ppm, steps_t_imu, t_ref; got {d!r}")
        unknown = sorted(set(d) - {"offsets_s", "drift_ppm", "steps_t_imu", "t_ref"})
        if unknown:
            raise InputError(where, f"clock: unknown key(s) {', '.join(map(str, unknown))}")
        try:
            return cls(
                tuple(np.atleast_1d(np.asarray(d["offsets_s"], dtype=np.float64)).tolist()),
                float(d.get("drift_ppm", 0.0)) * 1e-6,
                tuple(np.atleast_1d(np.asarray(d.get("steps_t_imu", []), dtype=np.float64)).tolist()),
                float(d.get("t_ref", 0.0)),
            )
        except (TypeError, ValueError) as err:
            raise InputError(where, f"clock: {err}") from None

    def describe(self, t_video0: float = 0.0) -> tuple[float, list[str]]:
        """``(offset where the video starts (s), ["drift +520 ppm", "2 steps: +120.3 ms at 14.02 s, ..."])``:
        the offset at video time ``t_video0``, and the steps' sizes and video times (just before each)."""
        t0 = float(self.to_imu(t_video0))
        t0 = t0 if math.isfinite(t0) else t_video0 - self.offsets[0]
        parts = [] if self.drift == 0.0 else [f"drift {self.drift * 1e6:+.0f} ppm"]
        if self.steps:
            at = [f"{s * 1e3:+.1f} ms at {v:.2f} s" for s, v in zip(self.step_sizes, self.step_t_video(), strict=True)]
            parts.append(f"{len(self.steps)} step{'s' if len(self.steps) > 1 else ''}: " + ", ".join(at))
        return float(self.offset(t0)), parts

    def step_t_video(self) -> list[float]:
        """Video time just before each step (the end of the earlier segment)."""
        return [self._video_on(j, s) for j, s in enumerate(self.steps)]


def to_video_clock(imu: ImuData, model: ClockModel) -> ImuData:
    """``imu`` with every timestamp mapped to the video clock by ``model`` (a caller then uses a time offset
    of 0). Where a negative step makes the log cover a stretch of video time twice, the earlier stretch is
    kept and the later one's samples are dropped until their video time passes the last kept one's, so the
    timestamps stay strictly increasing; a positive step leaves a gap (no samples) in video time."""
    if model.is_constant:
        return imu.shifted(model.offsets[0])
    tv = model.to_video(imu.t)
    if len(tv) < 2:
        return replace(imu, t=tv)
    reach = np.maximum.accumulate(tv)
    keep = np.r_[True, tv[1:] > reach[:-1]]
    acc = None if imu.accel is None else imu.accel[keep]
    return ImuData(tv[keep], imu.gyro[keep], acc)

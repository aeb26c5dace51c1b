"""Detect what a real IMU log gets wrong: gyro saturation, dropouts, non-physical timestamp holes, vibration bursts.

Pure numpy on the arrays of an :class:`~fwstab.imu.data.ImuData` (or any ``t``, ``gyro``): ``t`` float64 seconds on
whatever clock the caller passes (spans come back on that clock; a log's own clock for ``imu.csv``), ``gyro``
``(N, 3)`` rad/s in the log's axes (spans are per column). A :class:`Span` is ``[t0, t1]``, the first and last
affected sample times (for a gap: the times the missing samples would have had), with the sample indices and
its length in samples and seconds.

- **Saturation** (:func:`detect_saturation`): a sensor at its range reads one value, its full scale, until the
  motion comes back inside. Without a known full scale an axis side (+ or -) is saturated when it has a run of
  at least ``min_run`` samples within ``rtol`` of its extreme value (a smooth or noisy signal peaks on one
  sample); every sample at that ceiling then counts. Extremes below ``min_full_scale`` (1 rad/s = 57 deg/s,
  below the smallest gyro range, ±125 deg/s) are never a ceiling, so a still log's repeated quantized values
  are not taken for one. With the format's full scale known (``full_scale``, rad/s) any sample at it counts.
- **Dropouts** (:func:`detect_dropouts`): gaps between consecutive stamps longer than ``min_periods`` median
  sample periods; a gap of ``d`` seconds misses ``round(d / period) - 1`` samples.
- **Holes** (:func:`detect_holes`): gaps no logger stall explains: longer than ``hole_s`` (0.5 s) or than the
  video (``video_duration``); a caller should refuse such a log or cut it there.

:func:`detect_faults` runs all three into a :class:`FaultReport`; :func:`fault_warning` formats its one line,
e.g. ``imu.csv: gyro saturated at ±125.0 deg/s on 3.1 % of samples (x: 12 spans, 2.10–2.31 s, …); 6 dropouts
of 60–160 ms (first at 1.20 s)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

AXES = ("x", "y", "z")
HOLE_S = 0.5  # longer than any plausible logger stall (they last tens to a few hundred ms)


@dataclass(frozen=True)
class Span:
    """Affected samples ``[t0, t1]`` (seconds, the caller's clock): indices ``i0..i1`` of the log (for a gap, the
    logged samples before and after it), ``samples`` affected (for a gap, missing), ``duration`` = ``samples``
    sample periods (s); ``level``: the ceiling (rad/s, signed) for a saturated span."""

    t0: float
    t1: float
    i0: int
    i1: int
    samples: int
    duration: float
    level: float | None = None


@dataclass(frozen=True)
class FaultReport:
    """What :func:`detect_faults` found in one log."""

    n_samples: int
    period: float  # median sample period (s)
    saturated: tuple[tuple[Span, ...], tuple[Span, ...], tuple[Span, ...]]  # per gyro axis
    dropouts: tuple[Span, ...]
    holes: tuple[Span, ...]

    @property
    def clean(self) -> bool:
        return not (any(self.saturated) or self.dropouts or self.holes)

    def saturation_mask(self) -> np.ndarray:
        """``(N, 3)`` bool: the samples read at a ceiling."""
        m = np.zeros((self.n_samples, 3), bool)
        for a, spans in enumerate(self.saturated):
            for s in spans:
                m[s.i0 : s.i1 + 1, a] = True
        return m

    @property
    def saturated_fraction(self) -> float:
        """Fraction of the samples with at least one axis at its ceiling."""
        return float(self.saturation_mask().any(axis=1).mean()) if self.n_samples else 0.0

    def full_scale(self) -> tuple[float | None, float | None, float | None]:
        """Per axis the largest |ceiling| found (rad/s), None where the axis never saturated."""
        out = [max((abs(s.level) for s in spans if s.level is not None), default=None) for spans in self.saturated]
        return out[0], out[1], out[2]

    def warning(self, name: str = "imu.csv") -> str | None:
        return fault_warning(self, name)


def _runs(flag: np.ndarray) -> list[tuple[int, int]]:
    f = np.concatenate([[False], np.asarray(flag, bool), [False]]).astype(np.int8)
    d = np.diff(f)
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist(), strict=True))


def median_period(t: np.ndarray) -> float:
    """Median spacing of the stamps (s); nan for fewer than two."""
    t = np.asarray(t, dtype=np.float64)
    return float(np.median(np.diff(t))) if t.size > 1 else float("nan")


def detect_saturation(
    t: np.ndarray,
    gyro: np.ndarray,
    full_scale: float | np.ndarray | None = None,
    *,
    rtol: float = 1e-4,
    min_run: int = 3,
    min_full_scale: float = 1.0,
) -> tuple[tuple[Span, ...], tuple[Span, ...], tuple[Span, ...]]:
    """Per gyro axis, the runs of samples held at a ceiling (see the module docstring).

    ``full_scale``: the sensor's range (rad/s; one value or per axis) when the format states it: samples with
    ``|value| >= full_scale (1 - rtol)`` count. Otherwise each side's extreme is a ceiling when a run of
    ``min_run`` samples sits within ``rtol`` (relative) of it and it is at least ``min_full_scale`` rad/s."""
    t = np.asarray(t, dtype=np.float64)
    g = np.asarray(gyro, dtype=np.float64)
    period = median_period(t)
    fs = None if full_scale is None else np.broadcast_to(np.asarray(full_scale, dtype=np.float64), (3,))
    out: list[tuple[Span, ...]] = []
    for a in range(g.shape[1]):
        x = g[:, a]
        spans: list[Span] = []
        for sign in (1.0, -1.0):
            v = sign * x
            if v.size == 0:
                continue
            if fs is not None:
                level = float(fs[a])
                flag = v >= level * (1 - rtol)
            else:
                level = float(v.max())
                if level < min_full_scale:
                    continue
                flag = v >= level * (1 - rtol)
                if max((j - i + 1 for i, j in _runs(flag)), default=0) < min_run:
                    continue
            for i, j in _runs(flag):
                n = j - i + 1
                spans.append(Span(float(t[i]), float(t[j]), i, j, n, n * period, sign * level))
        out.append(tuple(sorted(spans, key=lambda s: s.i0)))
    return out[0], out[1], out[2]


def _gaps(t: np.ndarray, min_len: float, max_len: float) -> tuple[Span, ...]:
    t = np.asarray(t, dtype=np.float64)
    if t.size < 2:
        return ()
    period = median_period(t)
    dt = np.diff(t)
    out = []
    for i in np.flatnonzero((dt > min_len) & (dt <= max_len)).tolist():
        missing = max(1, int(round(dt[i] / period)) - 1)
        out.append(Span(float(t[i] + period), float(t[i + 1] - period), i, i + 1, missing, missing * period))
    return tuple(out)


def hole_threshold(hole_s: float = HOLE_S, video_duration: float | None = None) -> float:
    """The gap (s) beyond which a log has a non-physical hole: ``hole_s``, or the video's length if shorter."""
    return min(hole_s, video_duration) if video_duration is not None and video_duration > 0 else hole_s


def detect_dropouts(
    t: np.ndarray, *, min_periods: float = 2.5, hole_s: float = HOLE_S, video_duration: float | None = None
) -> tuple[Span, ...]:
    """Gaps longer than ``min_periods`` median sample periods, up to the hole threshold (:func:`hole_threshold`;
    longer ones are :func:`detect_holes`'). A span runs from the first to the last missing sample's time."""
    period = median_period(t)
    if not math.isfinite(period):
        return ()
    return _gaps(t, min_periods * period, hole_threshold(hole_s, video_duration))


def detect_holes(t: np.ndarray, *, hole_s: float = HOLE_S, video_duration: float | None = None) -> tuple[Span, ...]:
    """Gaps longer than :func:`hole_threshold`: no logger stall explains them (a wrong join, a corrupt stamp)."""
    return _gaps(t, hole_threshold(hole_s, video_duration), math.inf)


def detect_faults(
    t: np.ndarray,
    gyro: np.ndarray,
    full_scale: float | np.ndarray | None = None,
    *,
    video_duration: float | None = None,
    min_periods: float = 2.5,
    hole_s: float = HOLE_S,
) -> FaultReport:
    """Saturation, dropouts and holes of one log (``t`` s, ``gyro`` rad/s; see the module docstring)."""
    t = np.asarray(t, dtype=np.float64)
    return FaultReport(
        n_samples=int(t.size),
        period=median_period(t),
        saturated=detect_saturation(t, gyro, full_scale),
        dropouts=detect_dropouts(t, min_periods=min_periods, hole_s=hole_s, video_duration=video_duration),
        holes=detect_holes(t, hole_s=hole_s, video_duration=video_duration),
    )


def _s(x: float) -> str:
    return f"{x:.2f}"


def fault_warning(report: FaultReport, name: str = "imu.csv") -> str | None:
    """One line naming ``name`` and where its faults are (times on the clock of the ``t`` given), or None for a
    clean log."""
    if report.clean:
        return None
    parts = []
    if any(report.saturated):
        fs = [f for f in report.full_scale() if f is not None]
        lo, hi = math.degrees(min(fs)), math.degrees(max(fs))
        if hi - lo <= 0.01 * hi:
            at = f"±{hi:.1f} deg/s"
        else:
            at = ", ".join(
                f"{AXES[a]} ±{math.degrees(f):.1f}" for a, f in enumerate(report.full_scale()) if f is not None
            )
            at += " deg/s"
        axes = []
        for a, spans in enumerate(report.saturated):
            if spans:
                more = ", …" if len(spans) > 1 else ""
                n = f"{len(spans)} span{'s' if len(spans) > 1 else ''}"
                axes.append(f"{AXES[a]}: {n}, {_s(spans[0].t0)}–{_s(spans[0].t1)} s{more}")
        parts.append(
            f"gyro saturated at {at} on {100 * report.saturated_fraction:.1f} % of samples ({'; '.join(axes)})"
        )
    if report.dropouts:
        d = [s.duration * 1e3 for s in report.dropouts]
        n = len(d)
        size = f"{min(d):.0f} ms" if round(min(d)) == round(max(d)) else f"{min(d):.0f}–{max(d):.0f} ms"
        parts.append(f"{n} dropout{'s' if n > 1 else ''} of {size} (first at {_s(report.dropouts[0].t0)} s)")
    if report.holes:
        h = report.holes
        longest = max(h, key=lambda s: s.t1 - s.t0)
        parts.append(
            f"{len(h)} timestamp hole{'s' if len(h) > 1 else ''} no dropout explains "
            f"(longest {longest.t1 - longest.t0 + 2 * report.period:.2f} s after {_s(longest.t0 - report.period)} s)"
        )
    return f"{name}: " + "; ".join(parts)


def gyro_noise(gyro: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Per axis the white-noise level (rad/s per sample, 1 sigma) of a regularly sampled gyro: the robust
    scale of its fourth differences over ``sqrt(70)`` (white noise: ``var(Δ⁴x) = 70 σ²``; motion below a
    tenth of the sample rate contributes < 1e-3 of its amplitude). ``valid`` ``(N, 3)`` bool: samples to use
    (a difference touching an invalid one is skipped); nan where an axis has fewer than 10 differences."""
    g = np.asarray(gyro, dtype=np.float64)
    ok = np.ones(g.shape, bool) if valid is None else np.asarray(valid, bool)
    d4 = g[4:] - 4 * g[3:-1] + 6 * g[2:-2] - 4 * g[1:-3] + g[:-4]
    m4 = ok[4:] & ok[3:-1] & ok[2:-2] & ok[1:-3] & ok[:-4]
    out = np.full(g.shape[1], np.nan)
    for a in range(g.shape[1]):
        d = d4[m4[:, a], a]
        if d.size >= 10:
            out[a] = 1.4826 * float(np.median(np.abs(d))) / math.sqrt(70.0)
    return out


def detect_vibration(
    t: np.ndarray,
    gyro: np.ndarray,
    *,
    window_s: float = 0.04,
    ratio: float = 6.0,
    min_s: float = 0.02,
    pad_s: float = 0.02,
    join_s: float = 0.05,
) -> tuple[Span, ...]:
    """Vibration bursts: spans where the gyro's high-frequency energy (the RMS over ``window_s`` of its second
    differences, all axes) exceeds ``ratio`` times its median over the log, lasting at least ``min_s``,
    widened by ``pad_s`` each side (a burst's ramps). Motion itself (wing beats, manoeuvres below ~50 Hz at
    500 Hz) barely shows in second differences; white gyro noise sets the median. ``Span.level``: the burst's
    noise RMS per axis estimated as that energy over ``sqrt(6)`` (rad/s), its maximum over the span."""
    t = np.asarray(t, dtype=np.float64)
    g = np.asarray(gyro, dtype=np.float64)
    if t.size < 8:
        return ()
    period = median_period(t)
    d2 = np.zeros(t.size)
    d2[1:-1] = ((g[2:] - 2 * g[1:-1] + g[:-2]) ** 2).mean(axis=1)
    gap = np.diff(t) > 1.5 * period  # no difference across a dropout
    d2[1:-1][gap[1:] | gap[:-1]] = 0.0
    w = max(3, int(round(window_s / period)))
    energy = np.sqrt(np.convolve(d2, np.ones(w) / w, mode="same"))
    base = float(np.median(energy))
    if not base > 0:
        return ()
    pad = int(round(pad_s / period))
    out = []
    for i, j in _runs(energy > ratio * base):
        if (j - i + 1) * period < min_s:
            continue
        i, j = max(0, i - pad), min(t.size - 1, j + pad)
        level = float(energy[i : j + 1].max()) / math.sqrt(6.0)
        out.append(Span(float(t[i]), float(t[j]), i, j, j - i + 1, (j - i + 1) * period, level))
    merged: list[Span] = []
    join = int(round(join_s / period))
    for s in out:  # padded neighbours may overlap, or a burst's energy dip for a moment
        if merged and s.i0 <= merged[-1].i1 + 1 + join:
            m = merged[-1]
            n = s.i1 - m.i0 + 1
            merged[-1] = Span(m.t0, s.t1, m.i0, s.i1, n, n * period, max(m.level or 0.0, s.level or 0.0))
        else:
            merged.append(s)
    return tuple(merged)

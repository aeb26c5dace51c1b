"""The final estimate of a drifting or stepped IMU clock (:mod:`fwstab.motion.clock_sync`): each segment's offset
and the shared drift refitted on the pairs' band rotations with the gyro's gain fitted per axis, as the
constant clock's final estimate is.

The window fit (:func:`fwstab.motion.clock_fit.fit_windows`) gives the clock's structure (its steps, placed at
their frame pairs by :mod:`fwstab.motion.clock_steps`, and whether it drifts) and a first model; its offsets rest
on each window's whole-frame rotations, whose timing under a rolling shutter and whose amplitude (a flow that
sees only part of the rotation) bias them by tenths of a millisecond (docs/research/sync-accuracy.md). Here
(:func:`refine_clock`) the band samples (:func:`~fwstab.motion.clock_sync.band_samples`: each band of rows at
its own read-out time) of every segment, clear of its steps by :data:`CLEAR_FRAMES` frame periods, are cut into
pieces of at least :data:`PIECE_S` s; on an IMU clock with the current drift taken out, each piece's offset is
:func:`fwstab.motion.sync.estimate_offset` with ``gain=True`` within ±:data:`SEARCH_S` of the model's, at its
pairs' information-weighted time (:func:`~fwstab.motion.clock_search.offset_sigma`); the segments' offsets
and the drift are then the weighted least-squares line through the pieces (one intercept per segment, one
slope; a piece more than :data:`~fwstab.motion.clock_fit.CAP` standard errors off it is dropped and the line
fitted again), and all of it once more on the drift found. A clock the windows found without drift gets one
here when its slope is :data:`DRIFT_Z` standard errors from 0 (the standard errors scaled by the pieces'
scatter). Each step keeps its video time (:func:`~fwstab.motion.clock_search.refine_step`'s); its IMU time and
size follow from the new offsets. A segment with fewer than two pieces keeps its offset at the middle of its
video span (:func:`_held`: its intercept moves with the drift's change); nothing changes where no segment has
two pieces.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass, replace

import numpy as np

from fwstab.errors import InputError
from fwstab.imu.clock import ClockModel
from fwstab.imu.data import ImuData
from fwstab.motion.clock_fit import CAP, MAX_DRIFT, sigma_floor
from fwstab.motion.clock_search import imu_time, offset_sigma
from fwstab.motion.sync import estimate_offset

log = logging.getLogger(__name__)

#: a segment's band samples are cut into pieces of equal length (s of video), at least this long (one piece
#: where the segment is shorter) and of at least MIN_SAMPLES samples; chosen on validation among 1.0 / 0.5 / 0.25 /
#: 0.125 s (docs/research/sync-accuracy.md)
PIECE_S = 0.25
#: each piece's offset is searched within ±SEARCH_S of the model's (s)
SEARCH_S = 0.005
#: band samples within this many frame periods of a step (and of the gap a positive one leaves) are left out: a
#: pair spans one frame period, so one that close may straddle the step
CLEAR_FRAMES = 1.0
#: a drift not in the window fit is added when its slope is this many standard errors from 0 (3 and 2 alike on
#: validation at PIECE_S 0.25 s: docs/research/sync-accuracy.md)
DRIFT_Z = 3.0
#: fewest band samples in a piece
MIN_SAMPLES = 20


@dataclass(frozen=True)
class Piece:
    """One piece's offset (on the drift-free IMU clock, s), its standard error, its video time and segment."""

    offset: float
    sigma: float
    t_video: float
    segment: int


def drift_free(imu: ImuData, drift: float, t_ref: float) -> ImuData:
    """``imu`` on the clock ``t + drift (t - t_ref)`` (rates scaled to keep each rotation), where a clock of that
    drift is a constant offset per segment."""
    t = imu.t + drift * (imu.t - t_ref)
    return ImuData(t, imu.gyro / (1.0 + drift), imu.accel)


def segment_of(p: np.ndarray, steps, frame: float) -> np.ndarray:
    """Per video time ``p`` its segment, or -1 within :data:`CLEAR_FRAMES` frames of a step (or of its gap).
    ``steps``: :class:`~fwstab.motion.clock_steps.ClockStep` in time order."""
    seg = np.zeros(len(p), dtype=np.int64)
    near = np.zeros(len(p), dtype=bool)
    margin = CLEAR_FRAMES * frame
    for j, st in enumerate(steps):
        seg[p >= st.t_video] = j + 1
        near |= (p > st.t_video - margin) & (p < st.t_video + max(st.size, 0.0) + margin)
    return np.where(near, -1, seg)


def _pieces(imu_d, s_a, s_b, rv, seg, offsets: np.ndarray) -> list[Piece]:
    """The pieces' offsets (module docstring) on the drift-free IMU ``imu_d`` around each segment's ``offsets``."""
    p = 0.5 * (s_a + s_b)
    out = []
    for j in range(len(offsets)):
        idx = np.flatnonzero(seg == j)
        idx = idx[np.argsort(p[idx])]
        if idx.size < MIN_SAMPLES:
            continue
        span = float(p[idx[-1]] - p[idx[0]])
        n = max(1, min(int(span // PIECE_S), idx.size // MIN_SAMPLES))
        edges = p[idx[0]] + np.arange(1, n) * span / n
        for part in np.split(idx, np.searchsorted(p[idx], edges)):
            if part.size < MIN_SAMPLES:
                continue
            c = float(offsets[j])
            sa, sb, r = s_a[part], s_b[part], rv[part]
            sub = imu_d.slice(float(sa.min()) - c - SEARCH_S - 0.05, float(sb.max()) - c + SEARCH_S + 0.05)
            if len(sub) < 4:  # the log does not reach this piece (it ends early, or a gap)
                continue
            try:
                got = estimate_offset(sub, sa, sb, r, search=(c - SEARCH_S, c + SEARCH_S), gain=True)
            except InputError:
                continue
            if abs(got.offset - c) >= SEARCH_S - 1e-4:  # at the edge of the search: no minimum near the model's
                continue
            sigma, t = offset_sigma(sub, sa, sb, r, got.offset, got.cost)
            if math.isfinite(sigma) and sigma > 0:
                out.append(Piece(got.offset, sigma, t, j))
    return out


def _line(pieces: list[Piece], n_seg: int, with_drift: bool, t_ref: float):
    """Weighted least squares through the pieces: ``(intercepts (n_seg,) NaN where a segment has < 2 pieces,
    slope, its standard error, kept mask)`` or None; the IMU time of a piece is its video time minus its
    offset."""
    o = np.array([pc.offset for pc in pieces])
    s = sigma_floor(np.array([pc.sigma for pc in pieces]))
    x = np.array([pc.t_video for pc in pieces]) - o - t_ref
    g = np.array([pc.segment for pc in pieces])
    keep = np.ones(len(pieces), dtype=bool)
    for _ in range(2):
        segs = [j for j in range(n_seg) if (keep & (g == j)).sum() >= 2]
        if not segs or (with_drift and (keep & np.isin(g, segs)).sum() < len(segs) + 2):
            return None
        use = keep & np.isin(g, segs)
        cols = [(g[use] == j).astype(float) for j in segs] + ([x[use]] if with_drift else [])
        A = np.stack(cols, axis=1) / s[use, None]
        sol, *_ = np.linalg.lstsq(A, o[use] / s[use], rcond=None)
        a = np.full(n_seg, np.nan)
        a[segs] = sol[: len(segs)]
        d = float(sol[len(segs)]) if with_drift else 0.0
        fit = a[g] + d * x
        z = (o - fit) / s
        new = keep & ~(np.abs(z) > CAP)
        if np.array_equal(new, keep):
            break
        keep = new
    dof = int(use.sum()) - A.shape[1]
    scale = max(1.0, float(np.sum(z[use] ** 2)) / dof) if dof > 0 else 1.0
    d_sigma = math.inf
    if with_drift:
        cov = np.linalg.pinv(A.T @ A) * scale
        d_sigma = float(math.sqrt(max(cov[-1, -1], 0.0)))
    return a, d, d_sigma, use


def _held(offsets: np.ndarray, drift: float, new: float, t_ref: float, steps, p: np.ndarray) -> np.ndarray:
    """Each segment's intercept on the drift ``new`` that keeps its offset (``a + d (τ - t_ref)``, τ IMU time)
    at the middle of its video span (between its steps, the first and last at the samples' ends ``p``)."""
    cuts = [float(p.min()), *(st.t_video for st in steps), float(p.max())]
    mid = 0.5 * (np.array(cuts[:-1]) + np.array(cuts[1:]))
    tau = np.array([imu_time(np.array([m]), o, drift, t_ref)[0] for m, o in zip(mid, offsets, strict=True)])
    return offsets + (drift - new) * (tau - t_ref)


def refine_clock(
    imu: ImuData, s_a: np.ndarray, s_b: np.ndarray, rv: np.ndarray, model: ClockModel, steps, with_drift: bool
) -> tuple[ClockModel, list] | None:
    """``(model, steps)`` refitted on the band samples ``(s_a, s_b, rv)`` (module docstring), the steps with their
    IMU times and sizes on the new model; None when nothing could be refitted. ``steps``: ``model``'s
    :class:`~fwstab.motion.clock_steps.ClockStep` (their video times stay); ``with_drift``: the window fit's
    drift decision (without it a drift is added only when significant)."""
    ok = np.isfinite(rv).all(axis=1) & np.isfinite(s_a) & np.isfinite(s_b)
    if ok.sum() < 2 * MIN_SAMPLES:
        return None
    sa, sb, r = s_a[ok], s_b[ok], rv[ok]
    seg = segment_of(0.5 * (sa + sb), steps, float(np.median(sb - sa)))
    t_ref, n_seg = model.t_ref, len(model.offsets)
    offsets, drift = np.asarray(model.offsets, dtype=np.float64), float(model.drift)
    drifts = with_drift
    for it in range(2):
        pieces = _pieces(drift_free(imu, drift, t_ref), sa, sb, r, seg, offsets)
        got = _line(pieces, n_seg, True, t_ref) if drifts or it == 0 else None
        if not drifts and it == 0:  # a drift the windows did not find: kept when significant
            if got is not None:
                log.debug(f"clock refit: drift {got[1] * 1e6:+.0f} ± {got[2] * 1e6:.0f} ppm, {len(pieces)} pieces")
                drifts = abs(got[1]) > DRIFT_Z * got[2]
            got = got if drifts else _line(pieces, n_seg, False, t_ref)
        if got is None:
            if it == 0:
                return None
            break
        a, new = got[0], drift + got[1] * (1.0 + drift)
        if not abs(new) <= MAX_DRIFT:
            return None
        held = _held(offsets, drift, new, t_ref, steps, 0.5 * (sa + sb))
        offsets, drift = np.where(np.isfinite(a), a, held), new
        if not drifts:
            break
    moved = []
    for j, st in enumerate(steps):
        tau = float(imu_time(np.array([st.t_video]), offsets[j], drift, t_ref)[0])
        moved.append(replace(st, t_imu=tau, size=float(offsets[j + 1] - offsets[j])))
    taus = [st.t_imu for st in moved]
    if any(b <= a for a, b in itertools.pairwise(taus)):
        return None
    log.debug(
        "clock refit: offsets "
        + ", ".join(f"{o * 1e3:+.2f}" for o in offsets)
        + f" ms, drift {drift * 1e6:+.0f} ppm ({len(pieces)} pieces)"
    )
    return ClockModel(tuple(float(v) for v in offsets), drift, tuple(taus), t_ref), moved

"""Where the steps of the whole-flight sync (:mod:`fwstab.motion.clock_sync`) happen: a segment of its own for
the outlier windows at an end of the video (:func:`end_segments`), and each step of a window fit placed at its
frame pair among densely measured pairs (:func:`place_steps`)."""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass, replace

import numpy as np

from fwstab.motion.clock_fit import WindowFit, step_interval
from fwstab.motion.clock_search import (
    JUMP,
    edge_level,
    edge_offset,
    imu_time,
    locate_step,
    middle_level,
    refine,
    refine_step,
    step_gain,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ClockStep:
    """A step of the IMU clock: between frames ``pair`` and ``pair + 1``, at IMU time ``t_imu`` (video time
    ``t_video`` just before it), changing the offset by ``size`` s."""

    pair: int
    t_imu: float
    t_video: float
    size: float


def pair_times(t_start: np.ndarray, readout: float, pair: np.ndarray, rows: np.ndarray):
    """Read-out times ``(s_a, s_b)`` of the rows the rotation of pair ``(i, i + 1)`` rests on (video clock)."""
    i = np.asarray(pair, dtype=np.int64)
    return t_start[i] + rows[:, 0] * readout, t_start[i + 1] + rows[:, 1] * readout


def end_segments(fit: WindowFit, wins, measure, imu, t_start, readout: float, taus, grid: float) -> WindowFit:
    """``fit`` with a segment of its own for the outlier windows at either end of the video when the pairs
    from there to the nearest inlier window are on another offset at that end (:func:`~fwstab.motion.
    clock_search.edge_level`: the step in the first or last window interval that a fit needing two windows per
    segment calls an outlier, even inside the window; failing that :func:`~fwstab.motion.clock_search.
    edge_offset`, the offset estimated on the pairs after a change point); ``fit`` itself when there is none."""
    for first in (True, False):
        est = np.flatnonzero(np.isfinite(fit.offset))
        inl = est[fit.weight[est] > 0]
        if len(inl) < 2 or (est[0] == inl[0] if first else est[-1] == inl[-1]):
            continue
        edge, near = (est[0], inl[0]) if first else (est[-1], inl[-1])
        lo, hi = (wins[edge].start, wins[near].stop) if first else (wins[near].start, wins[edge].stop)
        dp, drv, drows = measure(lo, hi)
        s_a, s_b = pair_times(t_start, readout, dp, drows)
        ok = np.flatnonzero(np.isfinite(drv).all(axis=1))
        ok = ok[np.argsort(0.5 * (s_a[ok] + s_b[ok]))]
        sa, sb, r = s_a[ok], s_b[ok], drv[ok]
        known = int(((dp[ok] >= wins[near].start) & (dp[ok] < wins[near].stop - 1)).sum())
        j = 0 if first else len(fit.offsets) - 1
        got = edge_level(imu, sa, sb, r, float(fit.offsets[j]), fit.drift, fit.t_ref, taus, first, known)
        if got is None:
            search = (float(taus[0]), float(taus[-1]))
            got = edge_offset(imu, sa, sb, r, float(fit.offsets[j]), fit.drift, fit.t_ref, search, first, known)
        if got is None:
            continue
        c, n = got
        part = (np.arange(len(ok)) < n) if first else (np.arange(len(ok)) >= len(ok) - n)
        exact = _level(imu, sa, sb, r, part, c, fit, grid)
        if exact is None:
            continue
        # again on the pairs clear of the step (and of a gap it leaves) where it is placed
        lv = (exact[0], float(fit.offsets[j])) if first else (float(fit.offsets[j]), exact[0])
        at = locate_step(imu, sa, sb, r, *lv, fit.drift, fit.t_ref)
        if at is not None:
            p, frame = 0.5 * (sa + sb), float(np.median(sb - sa))
            clear = part & ((p < at[1] - frame) if first else (p > at[1] + max(lv[1] - lv[0], 0.0) + frame))
            exact = (_level(imu, sa, sb, r, clear, exact[0], fit, grid) if clear.sum() >= 5 else None) or exact
        c = exact[0]
        seg = fit.segment + 1 if first else fit.segment.copy()
        seg[edge] = 0 if first else len(fit.offsets)
        offset, weight, res = fit.offset.copy(), fit.weight.copy(), fit.residual.copy()
        offset[edge], weight[edge], res[edge] = exact[1], 1.0, 0.0
        offsets = np.r_[c, fit.offsets] if first else np.r_[fit.offsets, c]
        breaks = (int(edge) + 1, *fit.breaks) if first else (*fit.breaks, int(edge))
        fit = replace(fit, offsets=offsets, breaks=breaks, segment=seg, offset=offset, weight=weight, residual=res)
    return fit


def _level(imu, sa, sb, r, sel: np.ndarray, c: float, fit: WindowFit, grid: float):
    """``(offset at t_ref, offset measured)`` of the pairs ``sel`` near ``c`` (at t_ref; :func:`~fwstab.motion.
    clock_search.refine` on ``fit``'s drift), or None."""
    t_mid = float(np.mean(0.5 * (sa[sel] + sb[sel])))
    got = refine(imu, sa[sel], sb[sel], r[sel], c + fit.drift * (t_mid - c - fit.t_ref), grid)
    return None if got is None else (got[0] - fit.drift * (t_mid - got[0] - fit.t_ref), got[0])


def place_steps(fit: WindowFit, wins, measure, imu, t_start, readout: float, grid: float, confirm: bool):
    """Each step of ``fit`` placed among the densely measured pairs between the windows that disagree
    (``measure(lo, hi)``: the pairs of frames ``[lo, hi)``): ``(offsets, steps)``, or why not (a step has no
    measurable pair, the steps found are out of order, or, with ``confirm``, a step beside a segment of one
    window does not beat, on those pairs, both offsets alone by :data:`~fwstab.motion.clock_search.JUMP`
    nats; there the pairs reach one inlier window further into the other segment, whose first inlier window
    may hold the step itself and no pair of its offset after the step's gap)."""
    offsets, steps = [float(fit.offsets[0])], []
    inl = fit.weight > 0
    for j in range(len(fit.breaks)):
        wa, wb = step_interval(fit, j)
        n_a, n_b = (inl & (fit.segment == j)).sum(), (inl & (fit.segment == j + 1)).sum()
        lone = confirm and min(n_a, n_b) < 2
        if lone:  # the other segment's evidence: one more of its inlier windows (the first may hold the step)
            other = np.flatnonzero(inl & (fit.segment == (j + 1 if n_a < 2 else j)))
            wb = int(other[other > wb][0]) if n_a < 2 and (other > wb).any() else wb
            wa = int(other[other < wa][-1]) if n_a >= 2 and (other < wa).any() else wa
        dp, drv, drows = measure(wins[wa].start, wins[wb].stop)
        ds_a, ds_b = pair_times(t_start, readout, dp, drows)
        a, b = float(fit.offsets[j]), float(fit.offsets[j + 1])
        more = interval_steps(imu, ds_a, ds_b, drv, dp, a, b, fit, grid, JUMP if lone else None)
        if not more:
            return f"the clock step between windows {wa} and {wb} has no measurable frame pair"
        steps += [st for st, _ in more]
        offsets += [after for _, after in more]
    if any(b <= a for a, b in itertools.pairwise([s.t_imu for s in steps])):
        return "the clock steps found between the windows are out of order"
    return offsets, steps


def interval_steps(imu, s_a, s_b, rv, pair, a: float, b: float, fit: WindowFit, grid: float, min_gain=None):
    """The step(s) from segment offset ``a`` to ``b`` (at ``fit.t_ref``) among densely measured pairs: one, or
    two around a segment in between (:func:`~fwstab.motion.clock_search.middle_level`: steps closer together
    than the windows), each placed at its frame pair by :func:`~fwstab.motion.clock_search.locate_step`.
    ``[(ClockStep, offset after it at t_ref)]``; ``min_gain``: [] unless each step explains its pairs better
    than either level alone by that many nats (:func:`~fwstab.motion.clock_search.step_gain`)."""
    d, t_ref = fit.drift, fit.t_ref
    ok = np.flatnonzero(np.isfinite(rv).all(axis=1))
    if ok.size < 3:
        return []
    ok = ok[np.argsort(0.5 * (s_a[ok] + s_b[ok]))]
    sa, sb, r = s_a[ok], s_b[ok], rv[ok]
    levels, spans = [a, b], [(0, len(ok))]
    mid = middle_level(imu, sa, sb, r, a, b, d, t_ref, grid)
    if mid is not None:
        c, j1, j2 = mid
        got = refine(
            imu, sa[j1 + 1 : j2], sb[j1 + 1 : j2], r[j1 + 1 : j2], c + d * (0.5 * (sa[j1] + sb[j2]) - c - t_ref), grid
        )
        if got is not None:
            t_mid = float(np.mean(0.5 * (sa[j1 + 1 : j2] + sb[j1 + 1 : j2])))
            levels, spans = [a, got[0] - d * (t_mid - got[0] - t_ref), b], [(0, j2), (j1 + 1, len(ok))]
            log.debug(f"a segment between the windows: offset {levels[1] * 1e3:+.2f} ms over pairs {j1 + 1}..{j2 - 1}")
    out = []
    for j, (lo, hi) in enumerate(spans):
        idx = ok[lo:hi]
        got = locate_step(imu, s_a[idx], s_b[idx], rv[idx], levels[j], levels[j + 1], d, t_ref)
        if got is None:
            continue
        if min_gain is not None:
            gain = step_gain(imu, s_a[idx], s_b[idx], rv[idx], levels[j], levels[j + 1], d, t_ref)
            log.debug(f"a step beside a segment of one window: {gain:.1f} nats over either level alone")
            if not gain > min_gain:
                return []
        k, T = got
        frame = float(s_b[idx[k]] - s_a[idx[k]])
        T = refine_step(imu, s_a[idx], s_b[idx], rv[idx], levels[j], levels[j + 1], d, t_ref, T, frame)
        tau = float(imu_time(np.array([T]), levels[j], d, t_ref)[0])
        out.append((ClockStep(int(pair[idx[k]]), tau, T, levels[j + 1] - levels[j]), levels[j + 1]))
    return out

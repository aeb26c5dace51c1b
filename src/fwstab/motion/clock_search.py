"""The offset searches of the whole-flight sync (:mod:`fwstab.motion.clock_sync`): per chunk of frame pairs
a coarse cost curve, a path through the chunks, the exact refinement, and where a step happens.

- :func:`coarse_curves`: per chunk of pairs the cost of :func:`fwstab.motion.sync.estimate_offset`'s coarse
  search (trimmed mean of ``|g_k(τ) - r_k|²`` with the small-angle gyro integral) on a grid of offsets.
  A pair whose gyro span leaves the log sees the held end (no rotation) and so costs more: no pair is dropped,
  so the curves of one chunk are comparable across the grid.
- :func:`offset_path`: the offsets of consecutive chunks chosen together (Viterbi): each chunk's
  log-likelihood ``-1.5 w n log cost(τ)`` (``n`` pairs of 3 axes, Gaussian residuals of unknown variance,
  each pair weighted ``w`` = :data:`EVIDENCE`), moving
  freely by drift between chunks (``DRIFT_BAND``) and paying ``JUMP`` nats for a larger change (a step). One
  chunk whose motion aliases (a periodic wing beat) cannot pull the path away from its neighbours' offset
  unless its evidence beats two jumps.
- :func:`refine`: the exact refinement of :func:`~fwstab.motion.sync.estimate_offset` (integrated orientation,
  golden section to 0.05 ms) within ±2 grid steps of the path's offset, and a standard error from the cost's
  curvature (:func:`offset_sigma`).
- :func:`edge_level`: an offset that only the pairs at one end of an interval are on (a step in the
  first or last window).
- :func:`edge_offset`: the same where the pairs at that end fit no offset well (each measured on them alone).
- :func:`locate_step`: the frame pair where the offset changes from ``a`` to ``b``; :func:`step_gain`: by how
  much that step explains the pairs better than either offset alone.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import OrientationTrack
from fwstab.motion.sync import _cumulative, estimate_offset

log = logging.getLogger(__name__)

#: free change of the offset between chunks ``dt`` s apart: ``band[0] + band[1] * dt`` s (5000 ppm covers any
#: crystal); a larger change costs JUMP nats; splits of a step within TIE nats of the best (:func:`locate_step`)
DRIFT_BAND, JUMP, TIE = (0.004, 0.005), 20.0, 2.0
#: the weight of a chunk's log-likelihood: neighbouring pairs' residuals are far from independent (a periodic
#: motion makes an offset one period off nearly as good), so a pair counts as a quarter of one
EVIDENCE = 0.25


def coarse_curves(
    imu: ImuData,
    s_a: np.ndarray,
    s_b: np.ndarray,
    rv: np.ndarray,
    chunks: list[np.ndarray],
    taus: np.ndarray,
    keep: float = 0.9,
) -> np.ndarray:
    """``(C, T)`` trimmed-mean cost of each chunk (index arrays into the pairs) at each offset ``taus``."""
    cum = _cumulative(imu)
    out = np.full((len(chunks), len(taus)), np.nan)
    for c, idx in enumerate(chunks):
        idx = idx[np.isfinite(rv[idx]).all(axis=1)]
        if idx.size == 0:
            continue
        ta, tb = s_a[idx][None, :] - taus[:, None], s_b[idx][None, :] - taus[:, None]
        g = np.stack([np.interp(tb, imu.t, cum[:, i]) - np.interp(ta, imu.t, cum[:, i]) for i in range(3)], -1)
        e2 = ((g - rv[idx][None]) ** 2).sum(-1)
        k = max(1, int(math.ceil(keep * e2.shape[1])))
        out[c] = np.sort(e2, axis=1)[:, :k].mean(axis=1)
    return out


def offset_path(
    curves: np.ndarray,
    n_pairs: np.ndarray,
    t_mid: np.ndarray,
    taus: np.ndarray,
    first: tuple[float, float] | None = None,
    last: tuple[float, float] | None = None,
    jump: float = JUMP,
    band: tuple[float, float] = DRIFT_BAND,
    weight: float = EVIDENCE,
) -> np.ndarray:
    """Grid index of the offset of each chunk (Viterbi, see the module docstring); a chunk without pairs
    (NaN curve) follows its neighbours. ``first`` / ``last``: ``(lo, hi)`` the first / last chunk's offset
    must lie in (chunks at the two ends of a step's interval)."""
    C, T = curves.shape
    with np.errstate(divide="ignore", invalid="ignore"):
        ll = np.where(np.isfinite(curves), 1.5 * weight * n_pairs[:, None] * np.log(np.maximum(curves, 1e-300)), 0.0)
    ll = ll - np.nanmin(ll, axis=1, keepdims=True)
    for where, rng in ((0, first), (C - 1, last)):
        if rng is not None:
            ll[where] = np.where((taus >= rng[0]) & (taus <= rng[1]), ll[where], np.inf)
    step = float(taus[1] - taus[0]) if T > 1 else 1.0
    score, back = ll[0].copy(), np.zeros((C, T), dtype=np.int64)
    ar = np.arange(T)
    for c in range(1, C):
        w = int(math.ceil((band[0] + band[1] * abs(t_mid[c] - t_mid[c - 1])) / step))
        # best predecessor within the free band (a sliding minimum) or anywhere for a jump
        pad = np.pad(score, w, constant_values=np.inf)
        win = np.lib.stride_tricks.sliding_window_view(pad, 2 * w + 1)
        near = win.argmin(axis=1)
        near_val = win[ar, near]
        far = int(np.argmin(score))
        take_far = score[far] + jump < near_val
        back[c] = np.where(take_far, far, ar + near - w)
        score = np.where(take_far, score[far] + jump, near_val) + ll[c]
    path = np.zeros(C, dtype=np.int64)
    path[-1] = int(np.argmin(score))
    for c in range(C - 1, 0, -1):
        path[c - 1] = back[c, path[c]]
    return path


def offset_sigma(
    imu: ImuData, s_a: np.ndarray, s_b: np.ndarray, rotvec: np.ndarray, tau: float, cost: float
) -> tuple[float, float]:
    """``(standard error (s), time (s))`` of an offset ``tau``: the error from the cost's curvature,
    ``sqrt(σ_r² / Σ_k I_k)`` with ``σ_r² = cost / 3`` the residual variance per axis and ``I_k = |dg_k/dτ|²``
    (``dg_k/dτ = ω(s_a - τ) - ω(s_b - τ)``); the time is the pairs' video time weighted by ``I_k``, where the
    offset of a drifting clock is measured (the pairs with more angular acceleration weigh more)."""
    ok = np.isfinite(rotvec).all(axis=1)
    w = lambda t: np.stack([np.interp(t, imu.t, imu.gyro[:, i]) for i in range(3)], -1)  # noqa: E731
    dg = w(s_a[ok] - tau) - w(s_b[ok] - tau)
    ik = (dg**2).sum(-1)
    info = float(ik.sum())
    mid = 0.5 * (s_a[ok] + s_b[ok])
    if not info > 0:
        return math.inf, float(mid.mean()) if mid.size else math.nan
    return math.sqrt(max(cost, 1e-12) / 3.0 / info), float((ik * mid).sum() / info)


def refine(imu: ImuData, s_a, s_b, rv, tau: float, grid: float) -> tuple[float, float, float, float] | None:
    """``(offset, sigma, cost, time)``: the exact refinement within ±2 grid steps of ``tau``, its standard
    error and the video time it applies at (:func:`offset_sigma`); None when fewer than 5 pairs are covered
    there."""
    ok = np.isfinite(rv).all(axis=1)
    if ok.sum() < 5:
        return None
    lo, hi = tau - 2 * grid, tau + 2 * grid
    sub = imu.slice(float(s_a[ok].min()) - hi - 0.05, float(s_b[ok].max()) - lo + 0.05)
    if len(sub) < 4:
        return None
    try:
        r = estimate_offset(sub, s_a, s_b, rv, search=(lo, hi), coarse_step=grid)
    except InputError:
        return None
    sigma, t = offset_sigma(sub, s_a, s_b, rv, r.offset, r.cost)
    return r.offset, sigma, r.cost, t


def imu_time(s: np.ndarray, a: float, d: float, t_ref: float) -> np.ndarray:
    """IMU time that the segment ``offset = a + d (t - t_ref)`` maps to video time ``s``."""
    return (np.asarray(s, dtype=np.float64) - a + d * t_ref) / (1.0 + d)


def _pair_costs(track: OrientationTrack, s_a, s_b, rv, a: float, d: float, t_ref: float) -> np.ndarray:
    """``|g_k - r_k|²`` per pair: the gyro's rotation between the pair's read-out times on one segment vs the
    flow's."""
    qa = track.at(imu_time(s_a, a, d, t_ref), extrapolate=True)
    qb = track.at(imu_time(s_b, a, d, t_ref), extrapolate=True)
    g = quat_log(quat_mul(quat_conj(qa), qb))
    return ((g - rv) ** 2).sum(-1)


def in_log_gap(imu: ImuData, t_a: np.ndarray, t_b: np.ndarray, factor: float = 3.0) -> np.ndarray:
    """Whether the IMU-time span ``[t_a, t_b]`` of each pair crosses a hole in the log (a sample interval over
    ``factor`` x the median: a dropout). Such a pair's gyro rotation is an interpolation, whatever the offset
    that put it there, so it is no evidence for or against that offset."""
    t = imu.t
    dt = np.diff(t)
    if dt.size == 0:
        return np.zeros(np.shape(t_a), bool)
    G = np.r_[0, np.cumsum(dt > factor * np.median(dt))]
    ia = np.clip(np.searchsorted(t, t_a, side="right") - 1, 0, dt.size - 1)
    ib = np.clip(np.searchsorted(t, t_b, side="right") - 1, 0, dt.size - 1)
    return G[ib + 1] - G[ia] > 0


def _splits(imu: ImuData, s_a, s_b, rv, a: float, b: float, d: float, t_ref: float, holes: bool = False):
    """:func:`locate_step`'s costs: ``(order, p, cost, one_a, one_b, own)``, the pairs in time order (indices
    into the arrays) and their middles, the cost of the step in each, that of every pair on ``a`` / ``b`` alone
    and each pair's on its better offset; None with fewer than 3 pairs.
    ``holes``: a pair that one offset puts across a hole in the log (:func:`in_log_gap`) costs there what it
    costs on the other offset (or in a positive step's gap, if less), so that the hole neither draws the step
    nor repels it; the median where both do."""
    ok = np.flatnonzero(np.isfinite(rv).all(axis=1))
    if ok.size < 3:
        return None
    order = ok[np.argsort(0.5 * (s_a[ok] + s_b[ok]))]
    sa, sb, r = s_a[order], s_b[order], rv[order]
    p = 0.5 * (sa + sb)
    track = OrientationTrack.from_imu(imu)
    ca, cb = _pair_costs(track, sa, sb, r, a, d, t_ref), _pair_costs(track, sa, sb, r, b, d, t_ref)
    if holes:  # no evidence for or against: its cost at its best other place (the other offset, a step's gap)
        ha, hb = (in_log_gap(imu, imu_time(sa, o, d, t_ref), imu_time(sb, o, d, t_ref)) for o in (a, b))
        both = np.minimum(ca, cb)[~(ha | hb)]
        typical = float(np.median(both)) if both.size else float(np.median(np.minimum(ca, cb)))
        fa, fb = (np.minimum(c, (r**2).sum(-1) if b > a else np.inf) for c in (cb, ca))
        ca, cb = np.where(ha, np.where(hb, typical, fa), ca), np.where(hb, np.where(ha, typical, fb), cb)
    cap = 25.0 * float(np.median(np.minimum(ca, cb))) + 1e-12  # a foreground blip weighs no more than this
    ca, cb, cg = np.minimum(ca, cap), np.minimum(cb, cap), np.minimum((r**2).sum(-1), cap)
    CA, CB, CG = (np.r_[0.0, np.cumsum(c)] for c in (ca, cb, cg))
    m = len(p)
    k = np.arange(m)
    end = np.maximum(np.searchsorted(p, p + max(b - a, 0.0), side="left"), k + 1)  # the first pair after the gap
    cost = CA[k] + (CG[end] - CG[k + 1]) + (CB[m] - CB[end])
    return order, p, cost, float(CA[m]), float(CB[m]), np.minimum(ca, cb)


def locate_step(imu: ImuData, s_a, s_b, rv, a: float, b: float, d: float, t_ref: float) -> tuple[int, float] | None:
    """Where the offset changes from ``a`` to ``b`` (each ``+ d (t - t_ref)``) among pairs ``(s_a, s_b, rv)``:
    ``(k, T)``, the pair it happens in (index into the arrays) and its video time ``T`` (the pair's middle),
    minimising the cost of the pairs before it on ``a`` and those after on ``b``; for ``b > a`` the pairs in
    the gap ``[T, T + (b - a))`` that no sample measures cost their own ``|r|²`` (unexplained). None without
    pairs. For ``b < a`` the log measures a stretch of video twice, and every split inside it is right
    (:func:`~fwstab.imu.clock.to_video_clock` keeps the earlier stretch): of the splits within :data:`TIE` nats
    of the best (that stretch, widened by a hole in the log beside it, where one offset or the other sees no
    sample), the middle one of the run around the best."""
    if (got := _splits(imu, s_a, s_b, rv, a, b, d, t_ref, holes=True)) is None:
        return None
    order, p, cost, _, _, own = got
    j = int(np.argmin(cost))
    if b < a:  # the step's own pair on its better offset (a stretch no pair tells apart is flat): the middle
        cost = cost + own
        j = int(np.argmin(cost))
        far = np.flatnonzero(cost > cost[j] * math.exp(TIE / (1.5 * 2 * EVIDENCE * len(p))))  # within TIE nats
        lo, hi = int(far[far < j].max(initial=-1)) + 1, int(far[far > j].min(initial=len(p))) - 1
        j = (lo + hi) // 2
    return int(order[j]), float(p[j])


def step_gain(imu: ImuData, s_a, s_b, rv, a: float, b: float, d: float, t_ref: float) -> float:
    """How much better (nats, ``1.5 w m log(cost_level / cost_step)``, ``m`` pairs, ``w = 2`` :data:`EVIDENCE`
    as :func:`middle_level`) :func:`locate_step`'s step explains the pairs than the better of ``a`` and ``b``
    alone (a pair that either puts across a hole in the log costs the median); -inf without pairs."""
    got = _splits(imu, s_a, s_b, rv, a, b, d, t_ref, holes=True)
    if got is None:
        return -math.inf
    _, p, cost, one_a, one_b, *_ = got
    two = float(np.min(cost))
    return 1.5 * 2 * EVIDENCE * len(p) * math.log(max(min(one_a, one_b), 1e-300) / max(two, 1e-300))


def middle_level(
    imu: ImuData, s_a, s_b, rv, a: float, b: float, d: float, t_ref: float, grid: float, min_pairs: int = 5
) -> tuple[float, int, int] | None:
    """A segment between ``a`` and ``b`` (two steps closer together than the windows): pairs ``(s_a, s_b, rv)``
    in time order, ``(c, j1, j2)`` its offset (at ``t_ref``, on the coarse grid) and the pairs it spans
    ``(j1, j2)``, or None when one step explains them as well. Per-pair costs with the small-angle gyro
    integral, capped like :func:`locate_step`'s; for each ``c`` on a grid the best two splits come from prefix
    sums (pairs before ``j1`` on ``a``, between on ``c``, after ``j2`` on ``b``; with ``b > a`` the one step's
    gap, which no sample measures, costs nothing: an offset that matches the motion there by chance (a wing
    beat one period off) explains nothing the one step leaves unexplained; a pair that an offset puts across
    a hole in the log costs the median, :func:`in_log_gap`); kept when the
    log-likelihood gain ``1.5 w m log(cost_1 / cost_2)`` (``m`` pairs, ``w = 2`` :data:`EVIDENCE`) beats
    :data:`JUMP`."""
    m = len(s_a)
    if m < 2 * min_pairs + 3:
        return None
    cum = _cumulative(imu)
    p = 0.5 * (s_a + s_b)

    def costs(off: np.ndarray, typical: float) -> np.ndarray:  # (L, m) for offsets (L,) at t_ref
        o = off[:, None] + d * (p[None, :] - off[:, None] - t_ref)
        g = np.stack(
            [np.interp(s_b - o, imu.t, cum[:, i]) - np.interp(s_a - o, imu.t, cum[:, i]) for i in range(3)], -1
        )
        return np.where(in_log_gap(imu, s_a - o, s_b - o), typical, ((g - rv[None]) ** 2).sum(-1))

    both = np.fmin(costs(np.array([a]), math.nan)[0], costs(np.array([b]), math.nan)[0])
    typical = float(np.nanmedian(both)) if np.isfinite(both).any() else 0.0
    ca, cb = costs(np.array([a]), typical)[0], costs(np.array([b]), typical)[0]
    cap = 25.0 * float(np.median(np.minimum(ca, cb))) + 1e-12
    ca, cb = np.minimum(ca, cap), np.minimum(cb, cap)
    k = np.arange(m)
    CA, CB = np.r_[0.0, np.cumsum(ca)], np.r_[0.0, np.cumsum(cb)]
    end = np.maximum(np.searchsorted(p, p + max(b - a, 0.0), side="left"), k + 1)  # the one step's gap: no cost
    one = float(np.min(CA[k] + CB[m] - CB[end]))
    lo, hi = min(a, b) - 0.4, max(a, b) + 0.4
    levels = np.arange(lo, hi + 0.5 * grid, grid)
    best = None
    for chunk in np.array_split(levels, max(1, len(levels) // 64)):
        cc = np.minimum(costs(chunk, typical), cap)
        CC = np.concatenate([np.zeros((len(chunk), 1)), np.cumsum(cc, axis=1)], axis=1)
        # j1 + min_pairs < j2: head[j1] = CA[j1] - CC[j1 + 1], best over j1 <= j2 - min_pairs - 1
        head = CA[None, : m - 1] - CC[:, 1:m]
        run = np.minimum.accumulate(head, axis=1)
        j2 = np.arange(min_pairs + 1, m)
        tot = run[:, j2 - min_pairs - 1] + CC[:, j2] + (CB[m] - CB[j2 + 1])[None]
        i, jj = np.unravel_index(int(np.argmin(tot)), tot.shape)
        if best is None or tot[i, jj] < best[0]:
            J2 = int(j2[jj])
            J1 = int(np.argmin(head[i, : J2 - min_pairs]))
            best = (float(tot[i, jj]), float(chunk[i]), J1, J2)
    two, c, j1, j2 = best
    gain = 1.5 * 2 * EVIDENCE * m * math.log(max(one, 1e-300) / max(two, 1e-300))
    log.debug(f"a middle segment at {c * 1e3:+.1f} ms over pairs {j1}..{j2}: {gain:.1f} nats")
    if gain <= JUMP:
        return None
    if abs(c - a) < 2 * DRIFT_BAND[0] or abs(c - b) < 2 * DRIFT_BAND[0]:
        return None
    return c, j1, j2


def edge_level(
    imu: ImuData,
    s_a,
    s_b,
    rv,
    a: float,
    d: float,
    t_ref: float,
    levels: np.ndarray,
    first: bool,
    known: int,
    min_pairs: int = 5,
) -> tuple[float, int] | None:
    """Another offset that the pairs at the start (``first``) or the end of an interval are on: a step in the
    first or last window of the video, where one window (or part of one, when the step falls inside it) is
    all there is of a segment. Pairs ``(s_a, s_b, rv)`` in time order, the ``known`` at the other end on
    ``a`` (an inlier window's). ``(c, k)``: the offset (at ``t_ref``, from ``levels``) and how many pairs at
    that end are on it, or None unless the split explains the pairs better than ``a`` alone by :data:`JUMP`
    nats (``1.5 w m log(cost_a / cost_split)``, ``w = 2`` :data:`EVIDENCE`, as :func:`middle_level`). Per-pair
    costs with the small-angle gyro integral, each capped at 25x the median of the ``known`` pairs' on
    ``a``, that median where an offset puts the pair across a hole in the log (:func:`in_log_gap`: a dropout
    is no step); at least ``min_pairs`` on each side."""
    m = len(s_a)
    if m - known < min_pairs:
        return None
    order = np.arange(m) if first else np.arange(m)[::-1]  # the other offset's end first
    sa, sb, r = s_a[order], s_b[order], rv[order]
    cum = _cumulative(imu)
    p = 0.5 * (sa + sb)

    def costs(off: np.ndarray, typical: float) -> np.ndarray:  # (L, m) for offsets (L,) at t_ref
        o = off[:, None] + d * (p[None, :] - off[:, None] - t_ref)
        g = np.stack([np.interp(sb - o, imu.t, cum[:, i]) - np.interp(sa - o, imu.t, cum[:, i]) for i in range(3)], -1)
        return np.where(in_log_gap(imu, sa - o, sb - o), typical, ((g - r[None]) ** 2).sum(-1))

    ca = costs(np.array([a]), math.nan)[0]
    mine = ca[m - known :][np.isfinite(ca[m - known :])]
    if mine.size == 0:
        return None
    typical = float(np.median(mine))
    ca = costs(np.array([a]), typical)[0]
    cap = 25.0 * typical + 1e-12
    ca = np.minimum(ca, cap)
    CA = np.r_[0.0, np.cumsum(ca)]
    one = float(CA[m])
    k = np.arange(min_pairs, m - known + 1)  # pairs on c; pair k (the step's) costs nothing
    best = None
    for chunk in np.array_split(levels, max(1, len(levels) // 64)):
        CC = np.cumsum(np.minimum(costs(chunk, typical), cap), axis=1)
        tot = CC[:, k - 1] + (one - CA[np.minimum(k + 1, m)])[None]
        i, j = np.unravel_index(int(np.argmin(tot)), tot.shape)
        if best is None or tot[i, j] < best[0]:
            best = (float(tot[i, j]), float(chunk[i]), int(k[j]))
    two, c, n = best
    gain = 1.5 * 2 * EVIDENCE * m * math.log(max(one, 1e-300) / max(two, 1e-300))
    log.debug(f"an offset at the {'start' if first else 'end'}: {c * 1e3:+.1f} ms over {n} pairs, {gain:.1f} nats")
    if gain <= JUMP or abs(c - a) < 2 * DRIFT_BAND[0]:
        return None
    return c, n


def edge_offset(
    imu: ImuData,
    s_a,
    s_b,
    rv,
    a: float,
    d: float,
    t_ref: float,
    search: tuple[float, float],
    first: bool,
    known: int,
    stride: int = 5,
    min_pairs: int = 10,
) -> tuple[float, int] | None:
    """:func:`edge_level` where the pairs at that end fit no offset well (little motion, or flow that the gyro
    explains poorly: every pair there costs more than :func:`edge_level`'s cap at any offset, so its split
    gains nothing): ``(c, n)`` as there, the offset :func:`~fwstab.motion.sync.estimate_offset` finds (within
    ``search``) on the first (``first``) or last ``n`` pairs, every ``stride`` of ``n`` from ``min_pairs`` up
    to all but the ``known`` on ``a``, whichever of those makes the step that beats either offset alone by most
    (:func:`step_gain`, exact rotations, each pair capped at 25x the median); None unless that beats
    :data:`JUMP` nats."""
    m = len(s_a)
    if m - known < min_pairs:
        return None
    p = 0.5 * (s_a + s_b)
    sub = imu.slice(float(s_a.min()) - search[1] - 0.05, float(s_b.max()) - search[0] + 0.05)
    best, tried = None, []  # (gain, offset at t_ref, the two levels)
    for n in range(min_pairs, m - known + 1, stride):
        sel = slice(0, n) if first else slice(m - n, m)
        try:
            got = estimate_offset(sub, s_a[sel], s_b[sel], rv[sel], search=search)
        except InputError:
            continue
        c = got.offset - d * (float(np.mean(p[sel])) - got.offset - t_ref)
        if abs(c - a) < 2 * DRIFT_BAND[0] or any(abs(c - x) < DRIFT_BAND[0] for x in tried):
            continue
        tried.append(c)
        lv = (c, a) if first else (a, c)
        gain = step_gain(sub, s_a, s_b, rv, *lv, d, t_ref)
        log.debug(
            f"an offset at the {'start' if first else 'end'}: {c * 1e3:+.1f} ms over the pairs from {n}, "
            f"{gain:.1f} nats"
        )
        if best is None or gain > best[0]:
            best = (gain, c, lv)
    if best is None or best[0] <= JUMP:
        return None
    gain, c, lv = best
    at = locate_step(sub, s_a, s_b, rv, *lv, d, t_ref)
    n = 0 if at is None else (at[0] if first else m - 1 - at[0])
    if at is None or n < 5:
        return None
    frame = float(np.median(s_b - s_a))  # again on the pairs clear of the step (and of its gap), within ±10 ms
    clear = (p < at[1] - frame) if first else (p > at[1] + max(lv[1] - lv[0], 0.0) + frame)
    if clear.sum() >= min_pairs:
        t_mid = float(np.mean(p[clear]))
        local = c + d * (t_mid - c - t_ref)
        try:
            got = estimate_offset(sub, s_a[clear], s_b[clear], rv[clear], search=(local - 0.01, local + 0.01))
            c = got.offset - d * (t_mid - got.offset - t_ref)
        except InputError:
            pass
    return c, n


def refine_step(
    imu: ImuData, s_a, s_b, rv, a: float, b: float, d: float, t_ref: float, T0: float, half: float, step: float = 2.5e-4
) -> float:
    """The video time ``T`` where segment ``a`` ends, to ``step`` s within ``T0 ± half`` (a frame pair, from
    :func:`locate_step`): for each candidate the log near it is moved onto the video clock as
    :func:`~fwstab.imu.clock.to_video_clock` would and the pairs near it compared with their flow; the least
    squared difference wins. With a gap, its start decides which samples belong to which segment, so it is
    placed finely; a pair inside the candidate's gap sees only an interpolation, which fits smooth
    motion better than any measurement there, and so costs the median of the others."""
    from fwstab.imu.clock import ClockModel, to_video_clock

    gap = max(b - a, 0.0)
    near = np.flatnonzero(np.isfinite(rv).all(axis=1) & (s_b >= T0 - half - 0.1) & (s_a <= T0 + half + gap + 0.1))
    if near.size == 0:
        return T0
    sa, sb, r = s_a[near], s_b[near], rv[near]
    sub = imu.slice(float(sa.min()) - max(a, b) - 0.2, float(sb.max()) - min(a, b) + 0.2)
    best, best_T = math.inf, T0
    for T in np.arange(T0 - half, T0 + half + 0.5 * step, step):
        tau = float(imu_time(np.array([T]), a, d, t_ref)[0])
        mapped = to_video_clock(sub, ClockModel((a, b), d, (tau,), t_ref))
        if len(mapped) < 2:
            continue
        track = OrientationTrack.from_imu(mapped)
        qa, qb = (track.at(x, extrapolate=True) for x in (sa, sb))
        e = ((quat_log(quat_mul(quat_conj(qa), qb)) - r) ** 2).sum(-1)
        hole = (sa >= T) & (sb <= T + gap)  # measured by no sample: each costs what a typical pair does
        cost = float(e[~hole].sum() + hole.sum() * np.median(e[~hole])) if (~hole).any() else math.inf
        if cost < best:
            best, best_T = cost, float(T)
    return best_T

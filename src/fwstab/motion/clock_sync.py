"""Gyro-video sync over the whole flight: the IMU clock as a :class:`~fwstab.imu.clock.ClockModel`.

A drifting log (20-30 ms per minute) or a joined one (steps of ~300 ms) has no single offset. So the frame
budget of one sync window (``budget_frames`` decoded, ``budget_pairs`` frame pairs measured) is spread over the
video as ``K`` windows instead (:func:`plan_windows`):

- a window is ``L = max(MIN_WINDOW_S · fps, F / MAX_WINDOWS)`` frames, ``F = min(budget_frames, n_frames)``;
  ``K = F // L`` of them; each measures every ``s``-th pair so that all of them together measure at most
  ``budget_pairs`` (``s = ceil((L - 1) / (budget_pairs // K))``);
- in a video longer than the budget the windows are spread evenly, each moved back to start at a keyframe
  (:func:`fwstab.io.video_ranges.window_starts`: the seek decodes nothing outside the windows); a video within
  the budget is measured whole, exactly as one window over it (the same pairs), and cut into ``K`` windows;
  so are the first ``budget_frames`` frames of a video with too few keyframes to start ``MIN_WINDOWS`` at;
- a video shorter than ``MIN_WINDOWS · MIN_WINDOW_S`` (3 s) is not split: the caller keeps the single offset;
- with frames of 1280x720 or more (:data:`DENSE_PIXELS`) a spread window that would measure every ``s``-th pair
  (``s > 1``) measures as many consecutive pairs from its start instead, cut to the frames they need (at 1080p a
  frame's decode costs about as much as a pair's flow and fit: the same windows and pairs, half the decoding).

Per window the coarse cost of :func:`fwstab.motion.sync.estimate_offset` on a grid of ±``SEARCH_S`` (1 s: a step
of 300 ms on an offset of 200 ms is still inside) around the search centre gives up to ``CANDIDATES`` local
minima (a flapping flight is periodic: an offset one wing beat off can be nearly as good, or better, in one
window), each refined exactly with a standard error and the time it applies at (:mod:`fwstab.motion.
clock_search`); :func:`fwstab.motion.clock_fit.fit_windows` chooses constant / drift / steps and a candidate
per window. A constant result is re-estimated on all the windows' pairs together (one offset, the single-window
sync's over them, ±``SINGLE_S``), on each pair's rotations in :data:`FINAL_BANDS` bands of rows (a rolling
shutter's, :func:`sync_bands`: a rotation fitted to the whole frame blends rows read ~10 ms apart, each band's
is put at its own rows' read-out time) and with the gyro's gain fitted to the flow per axis
(:func:`fwstab.motion.sync.estimate_offset` ``gain=True``: blind to a flow that sees only part of the rotation,
as on noisy, hazy or compressed video): on clean synthetic clips the whole-frame rotations' offsets are off by
0.27 ms RMS, the bands' with the gain by 0.16 (docs/research/sync-accuracy.md); a drifting or stepped result's
segment offsets and drift are refitted the same way, piece by piece (:func:`fwstab.motion.clock_refine.
refine_clock`; :data:`REFINE`), and kept only where it explains those band samples better than the best constant
offset by :data:`~fwstab.motion.clock_check.MIN_GAIN` nats, else that constant is the result (:data:`CHECK`,
:mod:`fwstab.motion.clock_check`: a weak flow's windows can agree on another basin). Outlier windows at either
end of the video get a segment of their own when every pair from there to the nearest inlier window, measured,
shows another offset at that end
(:func:`~fwstab.motion.clock_search.edge_level`: a step in the first or last window interval, even inside the
window, which the fit cannot tell from an outlier; :func:`~fwstab.motion.clock_search.edge_offset` where the
pairs at that end fit no offset well, a quiet end); that step is kept only if, where it is placed, it explains
the pairs better than either offset alone by ``JUMP`` nats (:func:`~fwstab.motion.clock_search.step_gain`).
Each step is then placed where it happens: every pair between the two windows that disagree is measured (that
interval decoded only, widened over outlier windows beside it; a video measured whole, every pair, reuses its
pairs), a segment between two close steps is looked for (:func:`~fwstab.motion.clock_search.middle_level`),
each change is put at its frame pair (:func:`~fwstab.motion.clock_search.locate_step`) and then to 0.25 ms
(:func:`~fwstab.motion.clock_search.refine_step`), and finally onto the gyro's own discontinuity within a frame
period where the log has a decisive one (:mod:`fwstab.motion.clock_edges`; :data:`SHARPEN`). The search centre
is 0, or, when the log's clock is nowhere near the video's (a phone's epoch or boot time), the offset that
aligns their starts.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from fwstab.errors import InputError
from fwstab.imu.clock import ClockModel
from fwstab.imu.data import ImuData
from fwstab.motion.clock_check import MIN_GAIN, constant_gain
from fwstab.motion.clock_edges import sharpen_steps
from fwstab.motion.clock_fit import CAP, WindowFit, fit_windows, sigma_floor
from fwstab.motion.clock_refine import refine_clock
from fwstab.motion.clock_search import EVIDENCE, coarse_curves, refine
from fwstab.motion.clock_steps import ClockStep, end_segments, pair_times, place_steps
from fwstab.motion.sync import estimate_offset

log = logging.getLogger(__name__)

#: at most this many windows; each at least MIN_WINDOW_S long; fewer than MIN_WINDOWS: no clock model
MAX_WINDOWS, MIN_WINDOW_S, MIN_WINDOWS = 8, 1.0, 3
#: offsets searched within ±SEARCH_S of the centre; a constant within ±SINGLE_S of it is re-estimated over that
#: range as the single-window sync does; a step's interval is searched in chunks of CHUNK_PAIRS pairs
SEARCH_S, SINGLE_S, CHUNK_PAIRS = 1.0, 0.5, 10
#: a constant offset's final estimate rests on each pair's rotations in this many horizontal bands (each at its
#: own rows' read-out time; a rolling shutter's: :func:`sync_bands`), with the gyro scaled per axis to the flow's
#: amplitude (module docstring)
FINAL_BANDS = 2
#: from this many pixels per frame (1280x720) a spread window measures consecutive pairs, decoding only the frames
#: they need (module docstring): a 1080p frame's decode costs about as much CPU as a 320 px pair's flow and fit
DENSE_PIXELS = 1280 * 720
#: a window's candidate offsets: the deepest local minima of its coarse cost, at most CANDIDATES, each costing at
#: most CANDIDATE_RATIO x the deepest (:func:`fwstab.motion.clock_fit.fit_windows` chooses among them)
CANDIDATES, CANDIDATE_RATIO = 3, 4.0
#: a drifting or stepped clock's segment offsets and drift refitted on the bands with the gain
#: (:mod:`fwstab.motion.clock_refine`)
REFINE = True
#: each step then moved onto the gyro's change point within a frame period of it (:mod:`fwstab.motion.clock_edges`)
SHARPEN = True
#: a drifting or stepped clock is kept only where it explains the windows' band samples better than the best
#: constant by :data:`~fwstab.motion.clock_check.MIN_GAIN` nats (:func:`~fwstab.motion.clock_check.constant_gain`)
CHECK = True


@dataclass(frozen=True)
class WindowPlan:
    """Frame ranges ``[start, stop)`` of the windows, the pair stride inside each, and whether they tile one
    stretch of the video (measured in one pass, a pair belonging to its first frame's window)."""

    windows: list[tuple[int, int]]
    stride: int
    whole: bool

    @property
    def ranges(self) -> list[tuple[int, int]]:
        """The frame ranges decoded."""
        return [(self.windows[0][0], self.windows[-1][1])] if self.whole else self.windows


def plan_windows(
    n_frames: int, fps: float, budget_frames: int, budget_pairs: int | None, keyframes: Any = None
) -> WindowPlan | None:
    """The windows of the rule in the module docstring, or None when the video is shorter than
    :data:`MIN_WINDOWS` windows. ``keyframes``: a :class:`~fwstab.io.video_ranges.PacketIndex` (None: starts
    as wanted)."""
    from fwstab.io.video_ranges import window_starts

    F = min(int(budget_frames), n_frames)
    shortest = max(int(math.ceil(MIN_WINDOW_S * fps)), 2)
    if n_frames < MIN_WINDOWS * shortest:
        return None
    L = max(shortest, F // MAX_WINDOWS)
    if n_frames > budget_frames:
        K = max(1, F // L)
        wanted = np.linspace(0, n_frames - L, K).round().astype(int)
        starts = [int(w) for w in wanted] if keyframes is None else window_starts(keyframes, wanted)
        if len(starts) >= MIN_WINDOWS:
            wins = [(a, min(a + L, n_frames, b)) for a, b in zip(starts, [*starts[1:], n_frames], strict=True)]
            per = None if budget_pairs is None else max(1, int(budget_pairs) // len(wins))
            stride = 1 if per is None else max(1, math.ceil((L - 1) / per))
            if stride > 1 and keyframes is not None and keyframes.pixels >= DENSE_PIXELS:
                # the same pairs' count per window, consecutive: each window cut to the frames they need
                wins = [(a, min(b, a + math.ceil((b - a - 1) / stride) + 1)) for a, b in wins]
                stride = 1
            return WindowPlan(wins, stride, False)
        # too few keyframes to spread the windows: they tile the first budget_frames frames
    K = min(MAX_WINDOWS, F // L)
    edges = np.linspace(0, F, K + 1).round().astype(int)
    stride = 1 if budget_pairs is None else max(1, math.ceil((F - 1) / int(budget_pairs)))
    return WindowPlan([(int(a), int(b)) for a, b in itertools.pairwise(edges)], stride, True)


def plan_pairs(ranges: list[tuple[int, int]], stride: int, n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """``(pair (M,), measured (M,) bool)``: the frame pairs :func:`~fwstab.motion.rotation.ranged_flow_rotations`
    returns for ``ranges`` of a video of ``n_frames`` (every pair inside a joined range, by its first frame) and
    which of them it measures (every ``stride``-th from each joined range's start)."""
    from fwstab.io.video_ranges import merged_ranges

    pairs, on = [], []
    for a, b in merged_ranges(ranges):
        b = min(b, n_frames)
        if b - a < 2:
            continue
        k = np.arange(b - a - 1)
        pairs.append(a + k)
        on.append(k % max(1, int(stride)) == 0)
    if not pairs:
        return np.zeros(0, np.int64), np.zeros(0, bool)
    return np.concatenate(pairs).astype(np.int64), np.concatenate(on)


def search_centre(imu: ImuData, t_start: np.ndarray, half: float = 0.5) -> float:
    """0, or, when the log and the video lie apart by more than the search (a log stamped on epoch or boot
    time), the offset that aligns their starts."""
    if imu.t[-1] + half < t_start[0] or imu.t[0] - half > t_start[-1]:
        return float(t_start[0] - imu.t[0])
    return 0.0


@dataclass(frozen=True)
class SyncWindow:
    """One window: frames ``[start, stop)``, its centre on the video and the IMU clock, the offset measured
    there (s), its standard error, confidence and pairs; after the fit its residual (s), weight and segment."""

    start: int
    stop: int
    t_video: float
    t_imu: float
    offset: float
    sigma: float
    confidence: float
    n_pairs: int
    candidate: int = 0  # which of the window's cost minima the fit chose (0: the deepest)
    residual: float = math.nan
    weight: float = 0.0
    segment: int = 0


@dataclass(frozen=True)
class ClockSync:
    """The result: the model, the windows (fitted), the steps, and a confidence: a constant's is the single
    offset's over all the windows' pairs (:func:`fwstab.motion.sync.estimate_offset`'s), otherwise the mean
    over the windows of confidence x weight (an outlier window counts 0)."""

    model: ClockModel
    windows: tuple[SyncWindow, ...]
    steps: tuple[ClockStep, ...]
    confidence: float
    kind: str  # constant | drift | [drift + ]N step(s)
    stride: int
    frames_decoded: int
    pairs_measured: int
    pairs: tuple[np.ndarray, np.ndarray, np.ndarray] = field(repr=False)  # (s_a, s_b, rotvec) of the windows

    def table(self) -> str:
        """The per-window table (offsets in ms, times in s)."""
        head = " win   frames        t_video   offset (ms)  ± (ms)  conf  pairs  residual (ms)  weight  seg"
        rows = [head]
        for k, w in enumerate(self.windows):
            off = f"{w.offset * 1e3:+11.2f}" if math.isfinite(w.offset) else f"{'-':>11}"
            sig = f"{w.sigma * 1e3:6.2f}" if math.isfinite(w.sigma) else f"{'-':>6}"
            res = f"{w.residual * 1e3:+13.2f}" if math.isfinite(w.residual) else f"{'-':>13}"
            rows.append(
                f"{k:4d}  {w.start:5d}-{w.stop - 1:<5d}  {w.t_video:8.2f}  {off}  {sig}  {w.confidence:4.2f}  "
                f"{w.n_pairs:5d}  {res}  {w.weight:6.1f}  {w.segment:3d}"
            )
        return "\n".join(rows)


def _chunks_of(pair: np.ndarray, ranges: list[tuple[int, int]], whole: bool) -> list[np.ndarray]:
    """Indices of the pairs of each window (tiled: a pair belongs to its first frame's window)."""
    return [np.flatnonzero((pair >= a) & (pair < (b if whole else b - 1))) for a, b in ranges]


def _centres(s_a, s_b, chunks, fallback: np.ndarray) -> np.ndarray:
    """Mean video time of each chunk's measured pairs (``fallback`` where none is)."""
    out = np.array(fallback, dtype=np.float64)
    for c, idx in enumerate(chunks):
        m = 0.5 * (s_a[idx] + s_b[idx])
        if np.isfinite(m).any():
            out[c] = float(np.nanmean(m))
    return out


def _minima(curve: np.ndarray, taus: np.ndarray) -> list[float]:
    """The offsets of the deepest local minima of a coarse cost curve (at most :data:`CANDIDATES`, each within
    :data:`CANDIDATE_RATIO` of the deepest), deepest first."""
    c = np.where(np.isfinite(curve), curve, np.inf)
    if not np.isfinite(c).any():
        return []
    pad = np.r_[np.inf, c, np.inf]
    loc = np.flatnonzero((c <= pad[:-2]) & (c < pad[2:]))
    loc = loc[np.argsort(c[loc])][:CANDIDATES]
    return [float(taus[i]) for i in loc if c[i] <= CANDIDATE_RATIO * c[loc[0]]]


def _candidates(imu, s_a, s_b, rv, chunks, n_ok, curves, taus, grid, mids):
    """Per window its candidate offsets refined (:func:`~fwstab.motion.clock_search.refine`), by refined cost:
    ``(offset, sigma, cost, time)``, each ``(K, CANDIDATES)`` (NaN: none; the time defaults to ``mids``)."""
    O, S, Cost, Tm = (np.full((len(chunks), CANDIDATES), np.nan) for _ in range(4))
    for c, idx in enumerate(chunks):
        for m, tau in enumerate(_minima(curves[c], taus) if n_ok[c] >= 5 else []):
            got = refine(imu, s_a[idx], s_b[idx], rv[idx], tau, grid)
            if got is not None:
                O[c, m], S[c, m], Cost[c, m], Tm[c, m] = got
        order = np.argsort(np.where(np.isfinite(Cost[c]), Cost[c], np.inf))
        O[c], S[c], Cost[c], Tm[c] = O[c, order], S[c, order], Cost[c, order], Tm[c, order]
    return O, S, Cost, np.where(np.isfinite(Tm), Tm, mids[:, None])


def _grid(centre: float, half: float, step: float) -> np.ndarray:
    return centre + np.arange(-round(half / step), round(half / step) + 1) * step


def clock_sync(
    video: Any,
    t_start: np.ndarray,
    readout: float,
    imu: ImuData,
    cam: Any,
    flow: Any,
    budget_frames: int,
    budget_pairs: int | None,
    fps: float,
    progress: Callable[[int], None] | None = None,
    search_s: float = SEARCH_S,
    grid_s: float = 0.002,
    step: int = 4,
    measured: Callable[[np.ndarray, int, Any, int], tuple[np.ndarray, ...] | None] | None = None,
) -> ClockSync | None:
    """The IMU clock of ``video`` (frames at ``t_start``, video clock; rolling-shutter ``readout`` s) against
    ``imu`` (camera axes, its own clock), from flow at ``cam``'s size; None when the video is too short to
    split (:func:`plan_windows`). ``progress`` counts the windows' frames decoded. ``measured(pairs, step,
    cam, bands)``: ``flow``'s rotations ``(rotvec (M, 3), rows (M, 2), band_rotvec (M, bands, 3), band_rows
    (M, bands, 2))`` of the windows' measured pairs (first frames ``pairs``, :func:`plan_pairs`) from a pass
    that decodes the video anyway (the model's preparation), or None: the windows are then decoded here."""
    from fwstab.io.video_ranges import packet_index
    from fwstab.motion.rotation import ranged_band_rotations, ranged_flow_rotations

    n = len(t_start)
    index = packet_index(video)
    plan = plan_windows(n, fps, budget_frames, budget_pairs, index)
    if plan is None:
        return None
    ranges = plan.ranges
    bands = sync_bands(readout)
    got = None
    if measured is not None:
        pair, on = plan_pairs(ranges, plan.stride, index.n_frames)
        got = measured(pair[on], step, cam, bands)
    if got is not None:
        rv, rows = np.full((len(pair), 3), np.nan), np.full((len(pair), 2), np.nan)
        band_rv, band_rows = np.full((len(pair), bands, 3), np.nan), np.full((len(pair), bands, 2), np.nan)
        rv[on], rows[on], band_rv[on], band_rows[on] = got
    else:
        got = ranged_band_rotations(video, ranges, flow, cam, bands, step, progress, plan.stride, index)
        pair, rv, rows, band_rv, band_rows = got
    s_a, s_b = pair_times(t_start, readout, pair, rows)
    centre = search_centre(imu, t_start)
    taus = _grid(centre, search_s, grid_s)
    chunks = _chunks_of(pair, plan.windows, plan.whole)
    ok = np.isfinite(rv).all(axis=1)
    n_ok = np.array([int(ok[c].sum()) for c in chunks])
    mids = _centres(s_a, s_b, chunks, np.array([t_start[(a + b - 1) // 2] for a, b in plan.windows]))
    curves = coarse_curves(imu, s_a, s_b, rv, chunks, taus)
    O, S, Cost, Tm = _candidates(imu, s_a, s_b, rv, chunks, n_ok, curves, taus, grid_s, mids)
    with np.errstate(divide="ignore", invalid="ignore"):  # the prior of each candidate (χ² units)
        P = 3.0 * EVIDENCE * n_ok[:, None] * np.log(Cost / Cost[:, :1])
    if not np.isfinite(O[:, 0]).any():
        raise InputError(video, "sync: no window has 5 frame pairs covered by the IMU")
    fit = fit_windows(Tm, O, sigma_floor(S), P)
    decoded, measured = sum(b - a for a, b in ranges), int(ok.sum())
    dense = (pair, rv, rows) if plan.whole and plan.stride == 1 else None  # every pair measured already
    memo: dict = {}

    def measure(lo: int, hi: int):
        nonlocal decoded, measured
        if dense is not None:
            keep = (dense[0] >= lo) & (dense[0] < hi - 1)
            return tuple(x[keep] for x in dense)
        if (lo, hi) not in memo:
            memo[lo, hi] = ranged_flow_rotations(video, [(lo, hi)], flow, cam, step, None, 1, index)
            decoded, measured = decoded + (hi - lo), measured + int(np.isfinite(memo[lo, hi][1]).all(axis=1).sum())
        return memo[lo, hi]

    placed = None
    wins = _windows(fit, plan.windows, Tm, S, Cost, curves, n_ok, centre)
    ends = end_segments(fit, wins, measure, imu, t_start, readout, taus, grid_s)
    if ends is not fit:  # a step beside a segment of one window (or part of one): confirmed where placed
        e_wins = _windows(ends, plan.windows, Tm, S, Cost, curves, n_ok, centre)
        placed = place_steps(ends, e_wins, measure, imu, t_start, readout, grid_s, confirm=True)
        if not isinstance(placed, str):
            fit, wins = ends, e_wins
    if placed is None or isinstance(placed, str):
        placed = place_steps(fit, wins, measure, imu, t_start, readout, grid_s, confirm=False)
    if isinstance(placed, str):
        raise InputError(video, f"sync: {placed}")
    offsets, steps = placed
    for st in steps:
        log.info(f"clock step {st.size * 1e3:+.1f} ms at frame pair {st.pair} ({st.t_video:.3f} s)")
    if steps:  # each window against the final model, on the segment its IMU time falls in
        probe = ClockModel(tuple(offsets), fit.drift, tuple(s.t_imu for s in steps), fit.t_ref)
        wins = [_against(w, probe) for w in wins]
    conf = float(np.mean([w.confidence * w.weight for w in wins]))
    if not fit.breaks and not fit.with_drift:  # one offset, from every pair of the windows together
        near = (centre - SINGLE_S, centre + SINGLE_S) if abs(offsets[0] - centre) < SINGLE_S else None
        b_a, b_b, b_rv = band_samples(t_start, readout, pair, band_rv, band_rows)
        try:
            lim = near or (offsets[0] - 0.01, offsets[0] + 0.01)
            sr = estimate_offset(imu, b_a, b_b, b_rv, search=lim, gain=True)
            offsets, conf = [sr.offset], min(conf, sr.confidence) if near is None else sr.confidence
        except InputError:
            pass
    model = ClockModel(tuple(offsets), fit.drift, tuple(s.t_imu for s in steps), fit.t_ref)
    if not model.is_constant and REFINE:  # each segment's offset and the drift on the bands, with the gain
        b_a, b_b, b_rv = band_samples(t_start, readout, pair, band_rv, band_rows)
        got = refine_clock(imu, b_a, b_b, b_rv, model, list(steps), fit.with_drift)
        if got is not None:
            model, steps = got
    if steps and SHARPEN:  # each step onto the gyro's own discontinuity near it, where that is decisive
        model, steps = sharpen_steps(imu, model, list(steps), 1.0 / float(fps))
    if not model.is_constant and CHECK:  # against the best constant on every pair's bands
        b_a, b_b, b_rv = band_samples(t_start, readout, pair, band_rv, band_rows)
        gain, const = constant_gain(imu, b_a, b_b, b_rv, model, (centre - SINGLE_S, centre + SINGLE_S))
        log.info(
            f"the {_kind(model.drift != 0.0, len(steps))} clock explains the pairs by {gain:.1f} nats over one offset"
        )
        if const is not None and not gain > MIN_GAIN:
            model, steps, conf = ClockModel.constant(const.offset, fit.t_ref), (), const.confidence
            wins = [_against(w, model) for w in wins]
    kind = _kind(model.drift != 0.0, len(steps))
    return ClockSync(model, tuple(wins), tuple(steps), conf, kind, plan.stride, decoded, measured, (s_a, s_b, rv))


def sync_bands(readout: float) -> int:
    """How many bands the final offset rests on: :data:`FINAL_BANDS` for a rolling shutter (``readout > 0``),
    1 (the whole frame) for a global one, or one whose readout is unknown and taken as 0: there the bands would
    be read at times the model cannot tell apart."""
    return FINAL_BANDS if readout > 0 else 1


def band_samples(t_start: np.ndarray, readout: float, pair: np.ndarray, band_rv: np.ndarray, band_rows: np.ndarray):
    """The band rotations of the pairs ``pair`` (``(M, B, 3)``, rows ``(M, B, 2)``) as sync samples of their own:
    ``(s_a, s_b, rv)``, ``(M·B,)`` read-out times of each band's rows (:func:`~fwstab.motion.clock_steps.
    pair_times`) and ``(M·B, 3)`` rotations (NaN where a band had too few points: the sync skips them)."""
    B = band_rv.shape[1]
    i = np.repeat(np.asarray(pair, dtype=np.int64), B)
    s_a, s_b = pair_times(t_start, readout, i, band_rows.reshape(-1, 2))
    return s_a, s_b, band_rv.reshape(-1, 3)


def _windows(fit: WindowFit, ranges, Tm, S, Cost, curves, n_ok, centre: float) -> list[SyncWindow]:
    """The windows with the candidate ``fit`` chose, their confidence and their fit."""
    wins = []
    for c, (a, b) in enumerate(ranges):
        off, k = float(fit.offset[c]), int(fit.candidate[c])
        med = float(np.nanmedian(curves[c])) if np.isfinite(curves[c]).any() else math.nan
        conf = max(0.0, 1.0 - float(Cost[c, k]) / med) if math.isfinite(off) and med > 0 else 0.0
        tu = float(Tm[c, k] - (off if math.isfinite(off) else centre))
        fitted = (float(fit.residual[c]), float(fit.weight[c]), int(fit.segment[c]))
        wins.append(SyncWindow(a, b, float(Tm[c, k]), tu, off, float(S[c, k]), conf, int(n_ok[c]), k, *fitted))
    return wins


def _against(w: SyncWindow, model: ClockModel) -> SyncWindow:
    """A window's segment, residual and weight (inlier within CAP of its fit error) against ``model``."""
    if not math.isfinite(w.offset):
        return w
    res = float(w.offset - model.offset(w.t_imu))
    inlier = abs(res) <= CAP * float(sigma_floor(np.array([w.sigma]))[0])
    return replace(w, residual=res, weight=float(inlier), segment=int(model.segment(w.t_imu)))


def _kind(drift: bool, steps: int) -> str:
    if steps:
        return ("drift + " if drift else "") + f"{steps} step" + "s" * (steps > 1)
    return "drift" if drift else "constant"

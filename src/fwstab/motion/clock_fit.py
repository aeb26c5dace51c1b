"""The IMU clock fitted to per-window offsets: constant, constant + drift, or (drift +) steps (numpy only).

Input: per sync window ``w`` (in time order) its centre on the video clock ``t_w`` and one or more candidate
offsets ``o_wm`` (``t_video = t_imu + o``: the deepest minima of its sync cost; a periodic motion makes an
offset one period off nearly as good, so the best is not always the truth), each with a standard error
``σ_wm`` and a prior cost ``p_wm`` (0 for the window's best). Every model is

    o = a_seg(w) + d (u_w - t_ref),    u_w = t_w - o (the window's IMU time)

one drift ``d`` (or none; ``|d| <= MAX_DRIFT``) and segments split between consecutive windows (a step
between them), fitted by least squares with a truncated loss: per window the candidate of least
``min(z², cap²) + p`` is used (``z = (o - fit) / σ``; ``|z| > cap``: an outlier, costing ``cap²``), refitted
until the choices settle, from several initial drifts (0 and the slope of each two consecutive windows of a
segment) and per segment the offset most windows agree with, so that an outlier cannot drag the start. The
chosen model minimises

    score = Σ_w [min(z_w², cap²) + p_w] + drift_penalty [drift fitted] + step_penalty · steps

(χ² units; a step must buy 4 σ at the default, a drift 3 σ), so a clean clip comes out constant and a drifting
one a line unless the data pay for more. Every segment needs two inlier windows: one window that disagrees
alone is an outlier, never a segment of its own (so a step in the first or last window interval is not
found here: the windows there are outliers, and :mod:`fwstab.motion.clock_sync` looks for it on the pairs).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

#: the defaults of :func:`fit_windows` (χ² units: (offset error / σ)²)
CAP, DRIFT_PENALTY, STEP_PENALTY, MAX_STEPS = 5.0, 9.0, 16.0, 4
#: no clock drifts more than this (s/s; crystals are within a few hundred ppm, the worst logs ~2000 ppm)
MAX_DRIFT = 0.005


@dataclass(frozen=True)
class WindowFit:
    """The chosen model over the windows: ``offsets`` per segment at ``t_ref`` (s), ``drift`` (s/s),
    ``breaks`` (window index where each new segment starts), per window its ``segment``, ``residual``
    (``o_w - model``, s; NaN without an estimate) and ``weight`` (1 inlier, 0 outlier / no estimate)."""

    offsets: np.ndarray
    drift: float
    breaks: tuple[int, ...]
    t_ref: float
    segment: np.ndarray
    residual: np.ndarray
    weight: np.ndarray
    score: float
    with_drift: bool
    offset: np.ndarray | None = None  # (K,) the candidate offset chosen per window (s; NaN: none)
    candidate: np.ndarray | None = None  # (K,) its index among the window's candidates (0: its best)

    @property
    def kind(self) -> str:
        if self.breaks:
            return ("drift + " if self.with_drift else "") + f"{len(self.breaks)} step" + "s" * (len(self.breaks) > 1)
        return "drift" if self.with_drift else "constant"

    def at(self, u: np.ndarray, segment: np.ndarray) -> np.ndarray:
        """The model's offset at IMU times ``u`` on segments ``segment``."""
        return self.offsets[np.asarray(segment)] + self.drift * (np.asarray(u, dtype=np.float64) - self.t_ref)


def _starts(x: np.ndarray, o: np.ndarray, seg: np.ndarray, with_drift: bool) -> list[float]:
    """Initial drifts: 0, and (with drift) the slope between each two consecutive windows of a segment."""
    if not with_drift:
        return [0.0]
    out = [0.0]
    for i in range(len(x) - 1):
        if seg[i] == seg[i + 1] and x[i + 1] != x[i]:
            out.append(float((o[i + 1] - o[i]) / (x[i + 1] - x[i])))
    return out


def _mode(V: np.ndarray, S: np.ndarray, P: np.ndarray, cap: float) -> float:
    """The candidate value (``V (k, M)``, drift removed) that the most windows of a segment agree with: least
    ``Σ_w min_m [min(((V_wm - v) / S_wm)², cap²) + P_wm]``."""
    vals = V[np.isfinite(V)]
    if vals.size == 0:
        return math.nan
    cost = [np.nanmin(np.minimum(((V - v) / S) ** 2, cap**2) + P, axis=1).sum() for v in vals]
    return float(vals[int(np.argmin(cost))])


def _fit(tv, O, S, P, seg, n_seg, with_drift, t_ref, cap, iterations=8):
    """Truncated least squares of one model structure with a candidate chosen per window: ``(offsets, drift,
    chosen candidate, inlier mask, score)``, or None when a segment keeps fewer than two inliers."""
    K = O.shape[0]
    X = tv - O - t_ref  # each candidate's IMU time, from t_ref
    rows = np.arange(K)
    best = None
    for d0 in _starts(X[:, 0], O[:, 0], seg, with_drift):
        a = np.array([_mode(O[seg == j] - d0 * X[seg == j], S[seg == j], P[seg == j], cap) for j in range(n_seg)])
        d, pick = d0, None
        for _ in range(iterations):
            Z = (O - a[seg][:, None] - d * X) / S
            C = np.where(np.isfinite(Z), np.minimum(Z**2, cap**2) + P, np.inf)
            new = np.argmin(C, axis=1)
            if pick is not None and np.array_equal(new, pick):
                break
            pick = new
            z = Z[rows, pick]
            inl = np.abs(z) <= cap
            if any((inl & (seg == j)).sum() < 2 for j in range(n_seg)):
                pick = None
                break
            o, x, w = O[rows, pick][inl], X[rows, pick][inl], 1.0 / S[rows, pick][inl]
            cols = [(seg[inl] == j).astype(float) for j in range(n_seg)] + ([x] if with_drift else [])
            sol, *_ = np.linalg.lstsq(np.stack(cols, axis=1) * w[:, None], o * w, rcond=None)
            a, d = sol[:n_seg], (float(sol[n_seg]) if with_drift else 0.0)
        if pick is None:
            continue
        Z = (O - a[seg][:, None] - d * X) / S
        z = Z[rows, pick]
        inl = np.abs(z) <= cap
        if any((inl & (seg == j)).sum() < 2 for j in range(n_seg)) or abs(d) > MAX_DRIFT:
            continue
        score = float((np.minimum(z**2, cap**2) + P[rows, pick]).sum())
        if best is None or score < best[4]:
            best = (np.asarray(a, float), float(d), pick, inl, score)
    return best


def fit_windows(
    t_video: np.ndarray,
    offset: np.ndarray,
    sigma: np.ndarray,
    prior: np.ndarray | None = None,
    t_ref: float | None = None,
    cap: float = CAP,
    drift_penalty: float = DRIFT_PENALTY,
    step_penalty: float = STEP_PENALTY,
    max_steps: int = MAX_STEPS,
) -> WindowFit:
    """The penalised choice among constant, drift, and steps (with or without drift) between windows at video
    times ``t_video`` (increasing), for their offsets ``offset`` and standard errors ``sigma`` (s): ``(K,)``,
    or ``(K, M)`` candidates per window (NaN: none; ``t_video`` and ``sigma`` ``(K,)`` or per candidate) with
    ``prior`` ``(K, M)`` the cost (χ² units) of choosing each (0 for the best). A window's IMU time is
    ``t_video - offset``. ``t_ref`` (IMU clock): where
    the offsets are given (default the first window's)."""
    O = np.asarray(offset, dtype=np.float64)
    O = O.reshape(len(O), -1)
    tv = np.broadcast_to(np.asarray(t_video, dtype=np.float64).reshape(len(O), -1), O.shape).copy()
    S = np.broadcast_to(np.asarray(sigma, dtype=np.float64).reshape(len(tv), -1), O.shape).copy()
    P = np.zeros(O.shape) if prior is None else np.asarray(prior, dtype=np.float64).reshape(O.shape)
    bad = ~(np.isfinite(O) & np.isfinite(S) & (S > 0))
    O, S, P = np.where(bad, np.nan, O), np.where(bad, 1.0, S), np.where(bad, np.inf, P)
    ok = np.isfinite(O[:, 0])
    if ok.sum() == 0:
        raise ValueError("no window has an offset estimate")
    K = len(tv)
    t_ref = float(tv[ok][0, 0] - O[ok][0, 0]) if t_ref is None else float(t_ref)
    idx = np.flatnonzero(ok)
    best = None
    for n_steps in range(0, min(max_steps, len(idx) // 2 - 1) + 1):
        for brk in itertools.combinations(range(2, len(idx) - 1), n_steps):
            seg = np.searchsorted(np.asarray(brk, dtype=np.int64), np.arange(len(idx)), side="right")
            for with_drift in (False, True):
                if with_drift and len(idx) < 3:
                    continue
                got = _fit(tv[ok], O[ok], S[ok], P[ok], seg, n_steps + 1, with_drift, t_ref, cap)
                if got is None:
                    continue
                score = got[4] + drift_penalty * with_drift + step_penalty * n_steps
                if best is None or score < best[0] - 1e-9:
                    best = (score, got, brk, seg, with_drift)
    if best is None:  # fewer than two windows agree on anything: the best-supported constant, all weight 0
        o = float(np.median(O[ok, 0]))
        z = np.zeros(K, np.int64)
        return WindowFit(np.array([o]), 0.0, (), t_ref, z, O[:, 0] - o, np.zeros(K), math.inf, False, O[:, 0], z)
    score, (a, d, pick, inl, _), brk, seg_o, with_drift = best
    seg = np.zeros(K, dtype=np.int64)
    seg[ok] = seg_o
    seg[~ok] = np.maximum.accumulate(np.where(ok, seg, 0))[~ok]  # a window without estimate: the segment so far
    chosen = np.full(K, np.nan)
    chosen[ok] = O[ok][np.arange(len(idx)), pick]
    t_chosen = np.full(K, np.nan)
    t_chosen[ok] = tv[ok][np.arange(len(idx)), pick]
    res = chosen - a[seg] - d * (t_chosen - chosen - t_ref)
    weight = np.zeros(K)
    weight[ok] = inl.astype(float)
    cand = np.zeros(K, dtype=np.int64)
    cand[ok] = pick
    breaks = tuple(int(idx[b]) for b in brk)
    return WindowFit(a, d, breaks, t_ref, seg, res, weight, float(score), bool(with_drift), chosen, cand)


def step_interval(fit: WindowFit, j: int) -> tuple[int, int]:
    """The windows bounding step ``j``: the last inlier of the segment before it and the first inlier of the
    segment after it (indices into the windows), each moved outward past a run of outlier windows next to it
    (an outlier beside a step may be a segment too short for two windows: the interval then holds it), but
    not past the segments' other inliers."""
    inl = fit.weight > 0
    before = np.flatnonzero(inl & (fit.segment == j))
    after = np.flatnonzero(inl & (fit.segment == j + 1))
    wa, wb = int(before[-1]), int(after[0])
    if wa > 0 and not inl[wa - 1] and len(before) > 2:
        wa = int(before[before < wa][-1])
    if wb + 1 < len(inl) and not inl[wb + 1] and len(after) > 2:
        wb = int(after[after > wb][0])
    return wa, wb


def sigma_floor(sigma: np.ndarray, floor: float = 2.5e-4, scale: float = 3.0) -> np.ndarray:
    """Window standard errors for the fit: ``scale`` x the estimate (flow noise is not white) and at least
    ``floor`` s."""
    s = np.asarray(sigma, dtype=np.float64) * scale
    return np.where(np.isfinite(s), np.maximum(s, floor), math.nan)

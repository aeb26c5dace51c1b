"""The numerics of :mod:`fwstab.motion.repair` (its docstring states the model): flow-pair containers and
weights, gap filling, the bias fit (model 1) and the per-window Gauss–Newton solve (model 2) with its posterior
covariance. Pure numpy / scipy on arrays; times on the video clock, rates rad/s in camera axes."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fwstab.geometry.rotations import qconj, qlog, qmatrix, qmul, right_jacobian_inv
from fwstab.imu.data import ImuData
from fwstab.imu.faults import Span
from fwstab.imu.integrate import OrientationTrack, integrate_gyro

if TYPE_CHECKING:
    import scipy.sparse.linalg as spla

#: :func:`pair_sigma`'s calibration on the synthetic benchmark clips (DIS at 320 px wide, textured samples)
SIGMA_KAPPA, SIGMA_FLOOR = 20.0, math.radians(0.02)


def pair_sigma(inliers: np.ndarray, residual_deg: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Per-axis 1-sigma (rad) of a flow rotation from its fit: ``sqrt(floor² + (κ res / sqrt(n inliers))²)``
    (``res`` the median angular residual of the ``n`` samples in rad: a standard error of the fit, scaled by
    ``κ`` = :data:`SIGMA_KAPPA` for the correlation of neighbouring flow vectors); inf where the fit cannot be
    trusted (fewer than 50 textured samples, under half of them inliers, or no fit)."""
    inl, res, n = (np.asarray(x, dtype=np.float64) for x in (inliers, residual_deg, n))
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.sqrt(SIGMA_FLOOR**2 + (SIGMA_KAPPA * np.radians(res) / np.sqrt(n * inl)) ** 2)
    bad = ~np.isfinite(s) | (n < 50) | (inl < 0.5)
    return np.where(bad, np.inf, s)


@dataclass(frozen=True)
class PairRotations:
    """Flow rotations of frame pairs ``(frame[k], frame[k] + 1)``, or from ``frame[k]`` to a later frame for a row
    spanning a gap or burst (:mod:`fwstab.motion.repair_vision`): body rotation ``rotvec (K, 3)`` (rad) from
    video-clock read-out time ``s_a (K,)`` to ``s_b (K,)``; ``sigma (K,)`` per-axis 1-sigma (rad; inf =
    invalid)."""

    frame: np.ndarray
    s_a: np.ndarray
    s_b: np.ndarray
    rotvec: np.ndarray
    sigma: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.sigma) & np.isfinite(self.rotvec).all(axis=1) & (self.s_b > self.s_a)

    def __len__(self) -> int:
        return len(self.frame)


@dataclass(frozen=True)
class RepairConfig:
    """Settings of :func:`fwstab.motion.repair.repair_imu` (its docstring states the model they belong to)."""

    margin_s: float = 0.04  # clean gyro each side of a fault in its window
    calibrate: bool = True  # fit the gyro-vs-vision offset and 3x3 scale on fault-free pairs (>= min_pairs)
    min_pairs: int = 30
    bias: bool = False  # the offset is the gyro's bias: removed from the log (else vision is shifted to the gyro)
    misalignment: bool = False  # the 3x3 is the gyro's: corrected in the log (else vision is corrected)
    bias_knot_s: float = 0.5
    bias_prior: float = 0.02  # rad/s, 1 sigma of the first knot (a consumer MEMS gyro's turn-on bias)
    bias_walk: float = 0.01  # rad/s/√s between knots
    scale_prior: float = 0.05  # per entry of the 3x3, 1 sigma
    scale_vision: bool = True  # the flow's sigmas times its error scale on the calibration pairs, where above 1
    vision_scale_trim: float = 0.02  # that scale leaves out this share of the largest residuals (vision_scale)
    vision_scale_power: float = 2.0  # the sigmas times the scale to this power (validation: gyro-repair.md)
    max_bridge_s: float = 1.0  # longer gaps are left as they are
    max_sigma_deg: float = 0.5  # a span's rotation known worse than this (1 sigma): reported unrepaired
    huber_k: float = 2.5
    burst_prior_scale: float = 3.0  # the prior's sigma_d times this in a vibration burst
    gap_prior_scale: float = 4.0  # sigma_d x this over a gap's inserted samples (validation: gyro-repair.md)
    wingbeat: bool = True  # in a burst, the prior on the rate less the wing beat fitted around it
    wingbeat_prior_scale: float = 6.0  # that prior's sigma: the clean context's residual's times this
    wingbeat_gaps: bool = True  # over a gap's inserted rows too (the beat fitted on the clean gyro each side)
    wingbeat_gap_prior_scale: float = 4.0  # the prior's sigma there: the residual's times this (validation)
    wingbeat_gap_min_sigma_deg: float = 0.0  # the beat only over a gap whose best spanning flow's sigma exceeds this
    wingbeat_gap_min_explained: float = 0.9  # a gap's beat must explain this share of its clean context
    wingbeat_gap_min_cycles: float = 4.0  # and complete this many periods over it (periodic motion only)
    wingbeat_gap_context_s: float = 0.4  # s of clean gyro each side of a gap the beat is fitted on (validation)
    wingbeat_gap_harmonics: int = 4  # harmonics of the gap's beat (validation)
    gap_beat_cv: bool = True  # that scale chosen per clip on held-out gyro beside the gaps (repair_gapcv)
    gap_beat_cv_scales: tuple[float, ...] = (4.0, 2.0, 1.0, 0.5, 0.25)  # the scales it tries (never looser)
    gap_beat_cv_sep_s: float = 0.15  # s between a gap and each held-out stretch of its length
    gap_beat_cv_max_stretches: int = 16  # at most this many held-out stretches a clip (spread over it)
    gap_beat_cv_departure: float = 8.0  # a gap's flow this many times rougher than theirs: the configured scale
    wingbeat_saturation: bool = True  # over clipped samples too (the beat fitted on the unclipped rows around them)
    wingbeat_clip_prior_scale: float = 4.0  # the prior's sigma there: the residual's times this (validation)
    wingbeat_clip_context_s: float = 0.3  # s of unclipped gyro each side of a cluster of clipped rows
    wingbeat_clip_grid: tuple[int, int] = (11, 5)  # its fit's grid of f0 and f1 (fit_wingbeat's grid)
    burst_join_s: float = 0.05  # detected bursts closer than this are one (detect_vibration's join_s)
    iterations: int = 8  # Gauss-Newton steps at most


# ------------------------------------------------------------------------------------------------ helpers
def pair_rotations_of(t: np.ndarray, gyro: np.ndarray, s_a: np.ndarray, s_b: np.ndarray) -> np.ndarray:
    """``log(q(s_a)^-1 ⊗ q(s_b)) (K, 3)`` of the gyro ``(t, gyro)`` integrated as :mod:`fwstab.imu.integrate` does."""
    tr = OrientationTrack(t, integrate_gyro(t, gyro))
    return qlog(qmul(qconj(tr.at(s_a, extrapolate=True)), tr.at(s_b, extrapolate=True)))


def runs(flag: np.ndarray) -> list[tuple[int, int]]:
    f = np.concatenate([[False], np.asarray(flag, bool), [False]]).astype(np.int8)
    d = np.diff(f)
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist(), strict=True))


def window_span(s_a: np.ndarray, s_b: np.ndarray, t0: float, t1: float, margin: float) -> tuple[float, float]:
    """A solve window's time span around the fault rows ``[t0, t1]``: widened by ``margin`` and to the whole
    frame pairs ``(s_a, s_b)`` (the valid ones) over it, and by ``margin`` beyond those."""
    over = (s_b >= t0) & (s_a <= t1)
    lo, hi = t0 - margin, t1 + margin
    if over.any():
        lo, hi = min(lo, float(s_a[over].min()) - margin), max(hi, float(s_b[over].max()) + margin)
    return lo, hi


def fill_gaps(imu: ImuData, gaps: list[Span]) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """Samples with the ones each gap misses inserted evenly between its neighbours: ``t``, gyro (inserted rows
    linearly interpolated), accel (likewise), source index (-1 = inserted)."""
    t, g, a = imu.t, imu.gyro, imu.accel
    pieces_t, pieces_i = [], []
    start = 0
    for s in sorted(gaps, key=lambda s: s.i0):
        i = s.i0
        pieces_t.append(t[start : i + 1])
        pieces_i.append(np.arange(start, i + 1))
        frac = np.arange(1, s.samples + 1) / (s.samples + 1)
        pieces_t.append(t[i] + frac * (t[i + 1] - t[i]))
        pieces_i.append(np.full(s.samples, -1))
        start = i + 1
    pieces_t.append(t[start:])
    pieces_i.append(np.arange(start, len(t)))
    te, src = np.concatenate(pieces_t), np.concatenate(pieces_i).astype(np.int64)

    def interp(x: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(te, t, x[:, j]) for j in range(x.shape[1])], axis=1)

    ge = interp(g)
    ge[src >= 0] = g[src[src >= 0]]
    ae = None
    if a is not None:
        ae = interp(a)
        ae[src >= 0] = a[src[src >= 0]]
    return te, ge, ae, src


def hat_integrals(knots: np.ndarray, s_a: np.ndarray, s_b: np.ndarray) -> np.ndarray:
    """``(K_pairs, K_knots)``: ``∫_{s_a}^{s_b}`` of each knot's piecewise-linear hat (held flat beyond the end
    knots), exactly: the trapezoid rule on the pieces between the knots inside each span."""
    knots = np.asarray(knots, dtype=np.float64)
    K = len(knots)
    out = np.zeros((len(s_a), K))

    def add(p: int, x: float, weight: float) -> None:
        if K == 1:
            out[p, 0] += weight
            return
        j = int(np.clip(np.searchsorted(knots, x, side="right") - 1, 0, K - 2))
        lam = float(np.clip((x - knots[j]) / (knots[j + 1] - knots[j]), 0.0, 1.0))
        out[p, j] += weight * (1.0 - lam)
        out[p, j + 1] += weight * lam

    for p, (a, b) in enumerate(zip(np.asarray(s_a, float), np.asarray(s_b, float), strict=True)):
        pts = np.concatenate([[a], knots[(knots > a) & (knots < b)], [b]])
        for x0, x1 in itertools.pairwise(pts):
            add(p, x0, 0.5 * (x1 - x0))
            add(p, x1, 0.5 * (x1 - x0))
    return out


def vision_scale(z: np.ndarray, trim: float = 0.02) -> float:
    """How much larger the flow's errors are than its sigmas: the RMS of ``z (P,)`` (each calibration pair's
    residual over its sigma, per axis), its largest ``trim`` share left out (a few gross flow failures, which the
    Huber weights handle); 1 for a flow whose errors are as :func:`~fwstab.motion.repair.pair_sigma` models them."""
    z2 = np.sort(np.asarray(z, dtype=np.float64) ** 2)
    keep = z2[: max(1, int(math.ceil((1.0 - trim) * z2.size)))] if z2.size else z2
    return math.sqrt(float(keep.mean())) if keep.size else 1.0


def fit_calibration(
    t_span: tuple[float, float], pairs: PairRotations, resid: np.ndarray, theta: np.ndarray, cfg: RepairConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Knots ``(K,)``, offset ``b (K, 3)`` (rad/s), its 1-sigma ``(K, 3)`` and ``E (3, 3)`` with
    ``resid ≈ ∫ b dt + E theta`` on fault-free valid pairs (model 1 of :mod:`fwstab.motion.repair`; ``resid (P, 3)``
    gyro minus vision, ``theta (P, 3)`` the gyro's pair rotations); Huber-weighted, per axis. Last, the flow's
    error scale on those pairs (:func:`vision_scale` of their residuals after the fit)."""
    span = max(t_span[1] - t_span[0], 1e-3)
    k = max(2, int(math.ceil(span / cfg.bias_knot_s)) + 1)
    knots = np.linspace(t_span[0], t_span[1], k)
    B = hat_integrals(knots, pairs.s_a, pairs.s_b)  # (P, K)
    D = np.diff(np.eye(k), axis=0) / (cfg.bias_walk * np.sqrt(np.diff(knots)))[:, None]
    prior = np.vstack(
        [
            np.hstack([np.eye(k)[:1] / cfg.bias_prior, np.zeros((1, 3))]),  # the level, once
            np.hstack([D, np.zeros((k - 1, 3))]),
            np.hstack([np.zeros((3, k)), np.eye(3) / cfg.scale_prior]),
        ]
    )
    A0 = np.hstack([B, theta])
    w = np.ones(len(resid))
    sol = np.zeros((k + 3, 3))
    cov = np.zeros((k + 3, k + 3, 3))
    for _ in range(4):
        A = A0 * (np.sqrt(w) / pairs.sigma)[:, None]
        H = A.T @ A + prior.T @ prior
        Hi = np.linalg.inv(H)
        for a in range(3):
            cov[..., a] = Hi
            sol[:, a] = Hi @ (A.T @ (resid[:, a] * np.sqrt(w) / pairs.sigma))
        z = np.linalg.norm((resid - A0 @ sol) / pairs.sigma[:, None], axis=1) / math.sqrt(3.0)
        w = np.minimum(1.0, cfg.huber_k / np.maximum(z, 1e-12))
    sig = np.sqrt(np.stack([np.diag(cov[..., a])[:k] for a in range(3)], axis=1))
    z = np.linalg.norm((resid - A0 @ sol) / pairs.sigma[:, None], axis=1) / math.sqrt(3.0)
    return knots, sol[:k], sig, sol[k:].T, vision_scale(z, cfg.vision_scale_trim)


#: motion (wing beats and their harmonics, manoeuvres) stays below this; a vibration carrier above it is removed
MOTION_HZ = 50.0


def notch_burst(g: np.ndarray, period: float, floor: float) -> tuple[np.ndarray, np.ndarray]:
    """A vibration burst's samples ``g (n, 3)`` (regular, ``period`` s) with each axis's strongest carrier above
    :data:`MOTION_HZ` removed (the spectrum's peak, refined and fitted by least squares beside a cubic trend)
    and then low-passed there (zero-phase 4th-order Butterworth: no motion lives above it), and per sample the
    white noise the carrier left (rad/s, 1-sigma: the RMS of its second differences over ~20 ms, all axes, over
    ``sqrt(6)``; at least ``floor``). The low-pass keeps the noise's low frequencies, which are what the
    orientation integrates, so that level stays the samples' sigma."""
    n = len(g)
    out = np.array(g, dtype=np.float64, copy=True)
    if n < 16:
        return out, np.full(n, floor)
    k = np.arange(n) * period
    trend = np.vander((k - k.mean()) / max(float(np.ptp(k)), period), 4)
    freqs = np.fft.rfftfreq(n, period)
    df = freqs[1]
    for a in range(3):
        x = out[:, a]
        resid = x - trend @ np.linalg.lstsq(trend, x, rcond=None)[0]
        spec = np.abs(np.fft.rfft(resid * np.hanning(n)))
        band = freqs > MOTION_HZ
        if not band.any():
            continue
        f0 = float(freqs[band][np.argmax(spec[band])])
        best = None
        for f in np.linspace(f0 - df, f0 + df, 41):
            A = np.hstack([trend, np.cos(2 * np.pi * f * k)[:, None], np.sin(2 * np.pi * f * k)[:, None]])
            c, *_ = np.linalg.lstsq(A, x, rcond=None)
            e = float(((x - A @ c) ** 2).sum())
            if best is None or e < best[0]:
                best = (e, A[:, 4:] @ c[4:])
        assert best is not None
        out[:, a] = x - best[1]
    d2 = np.zeros(n)
    d2[1:-1] = ((out[2:] - 2 * out[1:-1] + out[:-2]) ** 2).mean(axis=1)
    d2[0], d2[-1] = d2[1], d2[-2]
    w = max(3, int(round(0.02 / period)))
    level = np.sqrt(np.convolve(d2, np.ones(w) / w, mode="same") / 6.0)
    if MOTION_HZ < 0.5 / period and n > 27:
        from scipy.signal import butter, filtfilt  # here: scipy.signal pulls in scipy.ndimage (start-up)

        b, a = butter(4, MOTION_HZ * 2.0 * period)
        out = filtfilt(b, a, out, axis=0)
    return np.ascontiguousarray(out), np.maximum(level, floor)


# ------------------------------------------------------------------------------------------ window solve
@dataclass
class Window:
    t: np.ndarray  # (n,) s
    y: np.ndarray  # (n, 3) bias-corrected gyro (the start)
    known: np.ndarray  # (n, 3) bool: a gyro measurement there
    bound: np.ndarray  # (n, 3) signed clipping bound in y units (nan: none)
    sig: np.ndarray  # (n,) gyro 1-sigma per sample
    sigma_d: np.ndarray  # (3,) prior 1-sigma of the second differences
    sigma_g: float
    s_a: np.ndarray
    s_b: np.ndarray
    rotvec: np.ndarray
    psig: np.ndarray
    burst: np.ndarray | None = None  # (n,) bool: vibration rows (the prior loosened there)
    burst_prior_scale: float = 3.0
    gap: np.ndarray | None = None  # (n,) bool: inserted rows of a gap (the prior loosened there)
    gap_prior_scale: float = 1.0
    prior_d2: np.ndarray | None = None  # (n, 3): the prior is on the second differences of x less these (a mean's)
    own_sigma_d: np.ndarray | None = None  # (n, 3): the prior's own sigma where finite (nan: sigma_d x its scale)


def _vision_rows(w: Window, x: np.ndarray, huber_k: float):
    """Whitened vision residuals ``(3P,)`` and their Jacobian (COO triplets) at rates ``x (n, 3)``."""
    q = integrate_gyro(w.t, x)
    tr = OrientationTrack(w.t, q)
    qa, qb = tr.at(w.s_a), tr.at(w.s_b)
    theta = qlog(qmul(qconj(qa), qb))
    r = (theta - w.rotvec) / w.psig[:, None]
    z = np.linalg.norm(r, axis=1) / math.sqrt(3.0)
    sw = np.sqrt(np.minimum(1.0, huber_k / np.maximum(z, 1e-12)))
    Jr = right_jacobian_inv(theta)
    Rq = qmatrix(q)
    Rb = qmatrix(qb)
    rows, cols, vals = [], [], []
    for k in range(len(w.s_a)):
        m0 = int(np.searchsorted(w.t, w.s_a[k], side="right")) - 1
        m1 = int(np.searchsorted(w.t, w.s_b[k], side="left")) - 1
        ms = np.arange(m0, m1 + 1)
        L = np.minimum(w.t[ms + 1], w.s_b[k]) - np.maximum(w.t[ms], w.s_a[k])
        blk = (sw[k] / w.psig[k]) * 0.5 * L[:, None, None] * (Jr[k] @ Rb[k].T @ Rq[ms])  # (m, 3, 3)
        for off in (0, 1):  # each interval feeds its two end samples
            j = ms + off
            rr = np.broadcast_to(3 * k + np.arange(3)[None, :, None], blk.shape)
            cc = np.broadcast_to(3 * j[:, None, None] + np.arange(3)[None, None, :], blk.shape)
            rows.append(rr.ravel())
            cols.append(cc.ravel())
            vals.append(blk.ravel())
    if not rows:
        return np.zeros(0), (np.zeros(0, int), np.zeros(0, int), np.zeros(0))
    return (r * sw[:, None]).ravel(), (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals))


def _fixed_rows(w: Window):
    """Whitened gyro and prior rows: ``(J0, target)`` with residual ``J0 x - target``."""
    import scipy.sparse as sp  # here: a clean log's run never loads scipy (~0.2 s of start-up)

    n = len(w.t)
    ii, aa = np.nonzero(w.known)
    rows = [np.arange(ii.size)]
    cols = [3 * ii + aa]
    vals = [1.0 / w.sig[ii]]
    tgt = [w.y[ii, aa] / w.sig[ii]]
    r0 = ii.size
    burst = np.zeros(n, bool) if w.burst is None else w.burst
    if n >= 3:
        i = np.repeat(np.arange(1, n - 1), 3)
        a = np.tile(np.arange(3), n - 2)
        rid = r0 + np.arange(i.size)
        gap = np.zeros(n, bool) if w.gap is None else w.gap
        scale = np.where(burst[i], w.burst_prior_scale, np.where(gap[i], w.gap_prior_scale, 1.0))
        sd = w.sigma_d[a] * scale
        if w.own_sigma_d is not None:
            own = w.own_sigma_d[i, a]
            sd = np.where(np.isfinite(own), own, sd)
        for d, c in ((-1, 1.0), (0, -2.0), (1, 1.0)):
            rows.append(rid)
            cols.append(3 * (i + d) + a)
            vals.append(c / sd)
        tgt.append(np.zeros(i.size) if w.prior_d2 is None else w.prior_d2[i, a] / sd)
        r0 += i.size
    J0 = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r0, 3 * n))
    return J0, np.concatenate(tgt)


def solve_window(w: Window, cfg: RepairConfig) -> tuple[np.ndarray, spla.SuperLU]:
    """Rates ``(n, 3)`` maximising the window's posterior (module docstring, model 2) and the factorised normal
    matrix (for covariances)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    n = len(w.t)
    x = w.y.copy()
    sat = np.isfinite(w.bound)
    x[sat] = w.bound[sat]
    for a in range(3):  # unknown, unclipped samples (gaps) start on the line between their neighbours
        miss = ~w.known[:, a] & ~sat[:, a]
        if miss.any():
            x[miss, a] = np.interp(w.t[miss], w.t[w.known[:, a]], w.y[w.known[:, a], a])
    J0, tgt = _fixed_rows(w)
    si, sa = np.nonzero(sat)
    sgn = np.sign(w.bound[si, sa])
    lu = None
    for _ in range(max(1, cfg.iterations)):
        xf = x.ravel()
        rv, (vr, vc, vv) = _vision_rows(w, x, cfg.huber_k)
        act = sgn * x[si, sa] < np.abs(w.bound[si, sa])
        k = int(act.sum())
        Jv = sp.csr_matrix((vv, (vr, vc)), shape=(rv.size, 3 * n))
        Js = sp.csr_matrix((sgn[act] / w.sigma_g, (np.arange(k), 3 * si[act] + sa[act])), shape=(k, 3 * n))
        rs = (sgn[act] * x[si[act], sa[act]] - np.abs(w.bound[si[act], sa[act]])) / w.sigma_g
        J = sp.vstack([J0, Jv, Js]).tocsc()
        r = np.concatenate([J0 @ xf - tgt, rv, rs])
        H = (J.T @ J).tocsc()
        H = H + sp.identity(3 * n, format="csc") * (1e-12 * float(H.diagonal().max()))
        lu = spla.splu(H)
        dx = -lu.solve(J.T @ r)
        x = (xf + dx).reshape(n, 3)
        if np.abs(dx).max() < 1e-9:
            break
    x[si, sa] = sgn * np.maximum(sgn * x[si, sa], np.abs(w.bound[si, sa]))
    assert lu is not None
    return x, lu


def normal_lu(w: Window, x: np.ndarray, cfg: RepairConfig) -> spla.SuperLU:
    """The window's factorised normal matrix linearised at the rates ``x (n, 3)`` (for the covariances of a
    solve whose rows differ from ``w``'s)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    n = len(w.t)
    J0, _ = _fixed_rows(w)
    sat = np.isfinite(w.bound)
    si, sa = np.nonzero(sat)
    sgn = np.sign(w.bound[si, sa])
    rv, (vr, vc, vv) = _vision_rows(w, x, cfg.huber_k)
    act = sgn * x[si, sa] <= np.abs(w.bound[si, sa])
    k = int(act.sum())
    Jv = sp.csr_matrix((vv, (vr, vc)), shape=(rv.size, 3 * n))
    Js = sp.csr_matrix((sgn[act] / w.sigma_g, (np.arange(k), 3 * si[act] + sa[act])), shape=(k, 3 * n))
    J = sp.vstack([J0, Jv, Js]).tocsc()
    H = (J.T @ J).tocsc()
    return spla.splu(H + sp.identity(3 * n, format="csc") * (1e-12 * float(H.diagonal().max())))


def integral_sigma(lu: spla.SuperLU, t: np.ndarray, r0: int, r1: int) -> float:
    """Posterior 1-sigma (rad, worst axis) of ``∫ ω dt`` over the intervals touching samples ``r0..r1``."""
    n = len(t)
    m = np.arange(max(r0 - 1, 0), min(r1, n - 2) + 1)
    c = np.zeros(n)
    np.add.at(c, m, 0.5 * np.diff(t)[m])
    np.add.at(c, m + 1, 0.5 * np.diff(t)[m])
    C = np.zeros((3 * n, 3))
    for a in range(3):
        C[a::3, a] = c
    var = np.einsum("ij,ij->j", C, lu.solve(C))
    return float(np.sqrt(max(float(var.max()), 0.0)))

"""Repair a faulty gyro log from the video's frame rotations (SPEC 5.1: the real path fuses both).

Pure functions on arrays. Input: an :class:`~fwstab.imu.data.ImuData` on the **video clock** (``t_video = t_imu +
offset`` already applied; camera axes; it may have gaps), the flow rotations of frame pairs
(:class:`PairRotations`: body rotation ``r_k`` from read-out time ``s_a`` to ``s_b``, ``q(s_b) = q(s_a) ⊗
exp(r_k)``, with a per-axis 1-sigma ``sigma_k`` from the flow fit's quality, :func:`pair_sigma`), and what
:func:`fwstab.imu.faults.detect_faults` / :func:`~fwstab.imu.faults.detect_vibration` found. Output: a repaired
``ImuData`` (every original sample kept at its time, the samples a gap misses inserted evenly at the log's
period; the clipped axes of saturated samples and every sample of a vibration burst replaced; everything else
untouched unless the gyro-vs-video offset / 3x3 is taken as the gyro's, ``bias`` / ``misalignment``) and a
:class:`RepairReport`. Downstream integrates it as any log (:mod:`fwstab.imu.integrate`: ``q_{k+1} = q_k ⊗
exp((ω_k + ω_{k+1}) / 2 · Δt)``, slerp between samples).

**Model** (a batch maximum a posteriori estimate, what an error-state Kalman filter with an RTS smoother computes,
solved by Gauss–Newton on sparse normal equations; :mod:`fwstab.motion.repair_solve` has the numerics).

1. *Calibration* (``calibrate``, on the valid frame pairs at least ``margin_s`` from any fault, when there are
   ``min_pairs``): ``log(q_g(s_a)^-1 q_g(s_b)) - r_k = ∫ b dt + E θ_k + n``, ``n ~ N(0, sigma_k²)`` (Huber
   weights), ``θ_k`` the gyro's pair rotation, ``b(t)`` piecewise linear on knots every ``bias_knot_s`` (prior
   ``b_0 ~ N(0, bias_prior²)``, random walk ``b_{j+1} - b_j ~ N(0, bias_walk² Δ)``), ``E`` a 3x3 (prior
   ``N(0, scale_prior²)`` per entry). Gyro and video disagree by ``b`` and ``E``; which of the two is wrong the
   data cannot say. By default both are taken as the *video's* (flow rotations on the synthetic benchmark
   clips read 2-7 % short and drift by 0.3-1.3 deg/s, from parallax and the flow itself, more than a MEMS
   gyro's bias): vision is corrected to ``r_k + E r_k + ∫ b dt`` before it is used, so a repaired span joins
   the gyro around it seamlessly. ``bias=True`` takes ``b`` as the gyro's (removed from every sample),
   ``misalignment=True`` takes ``E`` as the gyro's (``ω = (I - E) g``) and vision is left as measured there.
   The fit's residuals also say how good the flow is (``scale_vision``): ``s``, the RMS of each pair's residual
   over its sigma, its largest ``vision_scale_trim`` left out (:func:`~fwstab.motion.repair_solve.vision_scale`;
   0.5-0.7 on the synthetic validation clips, 0.7-1.35 under CRF 32 and blur, 0.7-2.4 on re-rendered footage);
   where ``s > 1`` every flow's sigma is multiplied by ``s ** vision_scale_power`` (the errors that matter are
   those inside a fault, larger still and correlated), so that the gyro's wing beat and the smoothness prior
   weigh more there.
2. *Rate* ``ω_i`` at every sample of a window around each fault (the fault widened by ``margin_s`` and to the
   whole frame pairs over it; faults closer than that share a window). Measurements, per axis:
   - gyro ``y_i = ω_i + n``, ``n ~ N(0, σ_g²)``, where the sample is trustworthy; ``σ_g`` the log's own white
     noise (:func:`fwstab.imu.faults.gyro_noise`); no gyro term on a clipped axis or an inserted sample;
   - in a vibration burst: ``y_i`` with the burst's narrowband carrier above 50 Hz removed and low-passed
     there (:func:`~fwstab.motion.repair_solve.notch_burst`), ``σ_i`` the broadband noise left (local; the
     orientation integrates its low frequencies, which the low-pass keeps);
   - prior: second differences ``ω_{i+1} - 2 ω_i + ω_{i-1} ~ N(0, σ_d²)`` (white angular jerk: the smoothest
     continuation is a cubic spline, which declips a sinusoid's peak to < 0.3 % when under a third of its period
     is clipped). ``σ_d²`` per axis = the mean square of the trustworthy samples' second differences minus
     their noise's ``6 σ_g²`` (the log's own motion sets how fast the rate may change); ``burst_prior_scale``
     times looser in a burst (a stationary prior against 1 rad/s of noise would flatten the wing beat),
     ``gap_prior_scale`` times over a gap's inserted samples (vision, the only measurement there, sets the shape);
     ``wingbeat``: in a burst whose surroundings show a wing beat, the prior is on ``ω - p`` instead, ``p`` the
     beat fitted on the clean gyro around the burst and its notched samples, with the fit's residual's sigma
     (:mod:`fwstab.motion.repair_wingbeat`); ``wingbeat_gaps``: over a gap's inserted samples likewise, the
     beat fitted on the clean gyro each side of it (only a periodic beat: at least ``wingbeat_gap_min_cycles``
     periods over the context, ``wingbeat_gap_min_explained`` of its variance), its sigma at most the gap's
     own smoothness prior's, its scale chosen per clip on held-out gyro (``gap_beat_cv``: stretches of clean
     gyro beside the gaps hidden and bridged at each scale, :mod:`fwstab.motion.repair_gapcv`);
     ``wingbeat_saturation``: over clipped samples likewise, the beat fitted on the unclipped gyro around each
     cluster of them (the smoothness prior alone flattens a clipped peak). Each row
     takes the beat of its nearest burst, gap or cluster only (none where that one has no beat);
   - saturation: a clipped sample read its full scale ``L``, so ``sign(L) (ω + b) >= |L|``: a one-sided
     penalty (active set, weight ``1/σ_g``) and a final clamp (not in a burst: there the noise clipped);
   - vision: ``log(q_ω(s_a)^-1 q_ω(s_b)) - r_k ~ N(0, sigma_k²)`` on every valid pair inside the window (the
     consecutive frames', those spanning a gap or burst and those from its anchor frames to every frame inside,
     :mod:`fwstab.motion.repair_vision`; Huber weights,
     ``huber_k`` sigmas), linearised with ``∂ log / ∂ω_i = J_r^-1(θ_k) R(q_b)^T R(q_i) · w_i`` (``w_i``
     the sample's trapezoid weight inside ``[s_a, s_b]``).
   Where vision is weak (large ``sigma_k``) the gyro and the prior dominate; where the gyro lies vision does.
3. *Uncertainty*: the posterior covariance of each fault span's rotation ``∫ ω dt`` (inverse normal matrix).
   A span whose rotation is known worse than ``max_sigma_deg`` (no valid frame rotation over it, or weak
   vision over a long gap) is reported unrepaired (it keeps the estimate); gaps longer than ``max_bridge_s``
   and faults outside the video are left as they are.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np

from fwstab.imu.data import ImuData
from fwstab.imu.faults import FaultReport, Span, gyro_noise
from fwstab.motion.repair_gapcv import GapInputs, gap_priors
from fwstab.motion.repair_solve import (
    PairRotations,
    RepairConfig,
    Window,
    fill_gaps,
    fit_calibration,
    hat_integrals,
    integral_sigma,
    normal_lu,
    notch_burst,
    pair_rotations_of,
    pair_sigma,
    runs,
    solve_window,
    window_span,
)
from fwstab.motion.repair_wingbeat import clipped_clusters

log = logging.getLogger(__name__)

__all__ = ["PairRotations", "RepairConfig", "RepairReport", "RepairSpan", "pair_sigma", "repair_imu"]


@dataclass(frozen=True)
class RepairSpan:
    """One repaired (or unrepairable) stretch: video-clock ``[t0, t1]``, the faults in it (``saturation``,
    ``dropout``, ``hole``, ``vibration``), the axes whose samples were unknown, frames ``[frame0, frame1]`` whose
    rotation it changes, the valid frame pairs over it, the posterior 1-sigma of its rotation (deg), and the RMS
    vision residual over those pairs with the raw and the repaired gyro (deg; nan without pairs)."""

    t0: float
    t1: float
    kinds: tuple[str, ...]
    axes: str
    frames: tuple[int, int] | None
    pairs: int
    sigma_deg: float
    residual_raw_deg: float
    residual_deg: float
    repaired: bool
    reason: str = ""


@dataclass(frozen=True)
class RepairReport:
    spans: tuple[RepairSpan, ...] = ()
    bias_knots: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (K,) s, video clock
    bias: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3) rad/s gyro minus vision
    bias_sigma: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # its 1-sigma
    bias_removed: bool = False  # True: taken as the gyro's and removed from the log; False: the video's
    scale: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # E: gyro minus vision per unit rotation
    scale_in_gyro: bool = False  # True: the log was corrected by I - E; False: vision by I + E
    vision_scale: float = 1.0  # the flow's errors on the calibration pairs over its sigmas, where applied (else 1)
    gap_beat_scale: float | None = None  # the gaps' beat prior scale their held-out gyro chose (None: configured)
    gap_beat_departed: int = 0  # windows bridged at the configured scale: a gap's flow unlike its context's
    gyro_noise: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))  # rad/s per sample
    pairs_used: int = 0
    source_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # (N_out,) -1 = inserted
    skipped: tuple[str, ...] = ()  # faults left alone (outside the video, gaps too long), one line each

    @property
    def changed(self) -> bool:
        return bool(self.spans) or self.bias_removed or self.scale_in_gyro

    @property
    def unrepaired(self) -> tuple[RepairSpan, ...]:
        return tuple(s for s in self.spans if not s.repaired)

    def summary(self) -> str:
        if not self.changed:
            return "gyro repair: nothing to repair"
        kinds: dict[str, int] = {}
        for s in self.spans:
            for k in s.kinds:
                kinds[k] = kinds.get(k, 0) + 1
        what = ", ".join(f"{n} {k}" for k, n in kinds.items()) or "no fault spans"
        bias = "no gyro-vs-video calibration (too few fault-free frame pairs)"
        if self.bias.size:
            b = np.degrees(np.abs(self.bias).max(axis=0))
            who = "removed from the gyro as its bias" if self.bias_removed else "taken as the video's"
            bias = f"gyro-minus-video offset up to [{b[0]:.2f}, {b[1]:.2f}, {b[2]:.2f}] deg/s {who}"
            if self.vision_scale > 1.0:
                bias += f"; the frame rotations {self.vision_scale:.1f}x less accurate than their fit says, weighted so"
        if self.gap_beat_scale is not None:
            bias += (
                f"; the gaps bridged leaning on the wing beat (its prior x{self.gap_beat_scale:g} the fit's residual, "
                "chosen on held-out gyro)"
            )
        return (
            f"gyro repaired from the video's frame rotations ({self.pairs_used} frame pairs): {what}; {bias}; "
            f"{len(self.unrepaired)} span(s) unrepaired"
        )

    def warning(self, name: str = "imu.csv") -> str | None:
        """One line naming the spans that could not be repaired (their frames), or None."""
        bad = self.unrepaired
        if not bad:
            return None
        items = []
        for s in bad[:4]:
            fr = f", frames {s.frames[0]}–{s.frames[1]}" if s.frames else ""
            items.append(f"{'+'.join(s.kinds)} {s.t0:.2f}–{s.t1:.2f} s{fr} ({s.reason})")
        more = f", and {len(bad) - 4} more" if len(bad) > 4 else ""
        return f"{name}: {len(bad)} gyro fault span(s) could not be repaired from the video: " + "; ".join(items) + more


def _overlaps(a0: float, a1: float, lo: float, hi: float) -> bool:
    return a1 >= lo and a0 <= hi


def _windows(t: np.ndarray, bad: np.ndarray, pairs: PairRotations, margin: float) -> list[tuple[int, int]]:
    """Row ranges ``[j0, j1]`` of the solve windows: each run of bad rows widened by ``margin`` and to the whole
    frame pairs over it, merged until every window starts and ends on good rows."""
    ok = pairs.valid
    s_a, s_b = pairs.s_a[ok], pairs.s_b[ok]
    iv = [list(window_span(s_a, s_b, float(t[r0]), float(t[r1]), margin)) for r0, r1 in runs(bad)]
    out: list[list[int]] = []
    for lo, hi in sorted(iv):
        j0 = max(0, int(np.searchsorted(t, lo, side="right")) - 1)
        j1 = min(len(t) - 1, int(np.searchsorted(t, hi, side="left")))
        while j0 > 0 and bad[j0]:
            j0 -= 1
        while j1 < len(t) - 1 and bad[j1]:
            j1 += 1
        if out and j0 <= out[-1][1]:
            out[-1][1] = max(out[-1][1], j1)
        else:
            out.append([j0, j1])
    return [(a, b) for a, b in out]


def _beat_gaps(te, orig, pos, gaps, pairs: PairRotations, cfg: RepairConfig):
    """``((t0, t1), rows)`` of each gap that takes the wing-beat prior: its bounding samples' times and its
    inserted rows; with ``wingbeat_gap_min_sigma_deg``, only gaps whose best valid flow across the whole gap is
    known worse than that (weak vision: the prior shapes the bridge)."""
    ok = pairs.valid
    out = []
    for s in gaps:
        a, b = int(pos[s.i0]), int(pos[s.i1])
        t0, t1 = float(te[a]), float(te[b])
        if cfg.wingbeat_gap_min_sigma_deg > 0:
            over = ok & (pairs.s_a <= te[a + 1]) & (pairs.s_b >= te[b - 1])
            best = math.degrees(float(pairs.sigma[over].min())) if over.any() else math.inf
            if best <= cfg.wingbeat_gap_min_sigma_deg:
                continue
        out.append(((t0, t1), _inserted(orig, pos, s)))
    return out


def _inserted(orig: np.ndarray, pos: np.ndarray, s: Span) -> np.ndarray:
    """``(n,)`` bool: the rows inserted into gap ``s``."""
    a, b = int(pos[s.i0]), int(pos[s.i1])
    rows = np.zeros(len(orig), bool)
    rows[a + 1 : b] = ~orig[a + 1 : b]
    return rows


def repair_imu(
    imu: ImuData,
    pairs: PairRotations,
    faults: FaultReport,
    *,
    vibration: tuple[Span, ...] = (),
    frame_t: np.ndarray | None = None,
    config: RepairConfig | None = None,
    vouch_exclude: np.ndarray | None = None,
) -> tuple[ImuData, RepairReport]:
    """The repaired gyro and its report (module docstring). ``imu``: video clock, camera axes; ``faults``:
    :func:`~fwstab.imu.faults.detect_faults` of ``imu.t, imu.gyro`` (its indices are ``imu``'s); ``vibration``:
    :func:`~fwstab.imu.faults.detect_vibration` spans; ``frame_t (N,)``: the frames' mid-row times (video clock;
    to name the frames a span changes and to limit the repair to the video); ``vouch_exclude (K,)``: pairs that
    shape the estimate but not the span's posterior sigma (the anchored flows, whose errors those from one anchor
    frame share, so as independent rows they would vouch for a span beyond what they know). Nothing to repair
    (no fault in the video and no pairs for a bias) returns ``imu`` itself."""
    cfg = config or RepairConfig()
    ok = pairs.valid
    if frame_t is not None and len(frame_t):
        video = (float(frame_t[0]), float(frame_t[-1]))
    elif ok.any():
        video = (float(pairs.s_a[ok].min()), float(pairs.s_b[ok].max()))
    else:
        video = (-math.inf, math.inf)
    skipped: list[str] = []
    gaps, kind_of_gap = [], []
    for kind, spans in (("dropout", faults.dropouts), ("hole", faults.holes)):
        for s in spans:
            if not _overlaps(s.t0, s.t1, *video):
                skipped.append(f"{kind} {s.t0:.3f}–{s.t1:.3f} s: outside the video")
            elif s.duration > cfg.max_bridge_s:
                skipped.append(f"{kind} {s.t0:.3f}–{s.t1:.3f} s: longer than {cfg.max_bridge_s:g} s, left as is")
            else:
                gaps.append(s)
                kind_of_gap.append(kind)
    sat_spans = [(a, s) for a, spans in enumerate(faults.saturated) for s in spans if _overlaps(s.t0, s.t1, *video)]
    vib = [s for s in vibration if _overlaps(s.t0, s.t1, *video)]
    if not (gaps or sat_spans or vib) and not ((cfg.bias or cfg.misalignment) and ok.sum() >= cfg.min_pairs):
        return imu, RepairReport(source_index=np.arange(len(imu)), skipped=tuple(skipped))

    te, ge, ae, src = fill_gaps(imu, gaps)
    n = len(te)
    orig = src >= 0
    pos = np.full(len(imu), -1)
    pos[src[orig]] = np.flatnonzero(orig)  # row of each original sample
    gap_kind = np.full(n, "", dtype=object)
    for s, kind in zip(gaps, kind_of_gap, strict=True):
        gap_kind[pos[s.i0] + 1 : pos[s.i1]] = kind
    level = np.full((n, 3), np.nan)
    for a, s in sat_spans:
        level[pos[s.i0] : pos[s.i1] + 1, a] = s.level
    satm = np.isfinite(level)
    vib_sig = np.zeros(n)
    for s in vib:
        m = (te >= s.t0) & (te <= s.t1)
        vib_sig[m] = np.maximum(vib_sig[m], float(s.level or 0.0))
    known = orig[:, None] & ~(satm & (vib_sig == 0)[:, None])  # clipped noise in a burst still measures
    clean = known & (vib_sig == 0)[:, None]

    sg = gyro_noise(ge, clean)
    sigma_g = float(np.nanmedian(sg)) if np.isfinite(sg).any() else 0.005
    d2 = ge[2:] - 2 * ge[1:-1] + ge[:-2]
    c3 = clean[2:] & clean[1:-1] & clean[:-2]
    sigma_d = np.array(
        [
            math.sqrt(max(float(np.mean(d2[c3[:, a], a] ** 2)) - 6 * sigma_g**2, sigma_g**2))
            if c3[:, a].any()
            else 10 * sigma_g
            for a in range(3)
        ]
    )

    bad = satm.any(axis=1) | ~orig | (vib_sig > 0)
    bad_runs = runs(bad)
    theta_raw = pair_rotations_of(imu.t, imu.gyro, pairs.s_a[ok], pairs.s_b[ok]) if ok.any() else np.zeros((0, 3))
    free = np.ones(int(ok.sum()), bool)
    sa_ok, sb_ok = pairs.s_a[ok], pairs.s_b[ok]
    for r0, r1 in bad_runs:
        free &= ~((sb_ok >= te[r0] - cfg.margin_s) & (sa_ok <= te[r1] + cfg.margin_s))
    knots, off, off_sig, E, v_scale = np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((3, 3)), 1.0
    if cfg.calibrate and free.sum() >= cfg.min_pairs:
        sub = PairRotations(
            pairs.frame[ok][free], sa_ok[free], sb_ok[free], pairs.rotvec[ok][free], pairs.sigma[ok][free]
        )
        t_span = (float(sa_ok.min()), float(sb_ok.max()))
        knots, off, off_sig, E, v_scale = fit_calibration(
            t_span, sub, theta_raw[free] - sub.rotvec, theta_raw[free], cfg
        )
    fitted = knots.size > 0
    # a flow worse than its sigmas say (measured against the gyro on the fault-free pairs) weighs less everywhere
    psig = pairs.sigma * max(1.0, v_scale) ** cfg.vision_scale_power if cfg.scale_vision else pairs.sigma
    b_t = np.zeros((n, 3))
    if cfg.bias and fitted:
        b_t = np.stack([np.interp(te, knots, off[:, a]) for a in range(3)], axis=1)
    g_use = ge.copy()
    for s in vib:  # the carrier out, the broadband noise left (module docstring)
        m = (te >= s.t0) & (te <= s.t1)
        g_use[m], vib_sig[m] = notch_burst(ge[m], faults.period, sigma_g)
    y = g_use - b_t
    # every burst, gap (and clipped cluster); each row takes the beat of its nearest one only (none if it has none)
    blind = [((s.t0, s.t1), (te >= s.t0) & (te <= s.t1), "burst") for s in vib]
    blind += [((float(te[pos[s.i0]]), float(te[pos[s.i1]])), _inserted(orig, pos, s), "gap") for s in gaps]
    if cfg.wingbeat_saturation:
        blind += [(span, rows, "clip") for span, rows in clipped_clusters(te, satm.any(axis=1) & (vib_sig == 0))]
    beat_gaps = {g for g, _ in _beat_gaps(te, orig, pos, gaps, pairs, cfg)} if cfg.wingbeat_gaps else set()
    use = {"burst": cfg.wingbeat, "clip": True}
    on = [use.get(k, span in beat_gaps) for span, _, k in blind]
    row_sig = np.where(vib_sig > 0, np.maximum(vib_sig, sigma_g), sigma_g)
    f_cal = pairs.rotvec.copy()  # vision in the gyro's terms: what the gyro would read over each pair
    if fitted and not cfg.misalignment:
        f_cal = f_cal + f_cal @ E.T
    if fitted and not cfg.bias and ok.any():
        f_cal[ok] += hat_integrals(knots, sa_ok, sb_ok) @ off
    y_win = y @ (np.eye(3) - E).T if cfg.misalignment and fitted else y
    cv_gaps = [span for (span, _, k), o in zip(blind, on, strict=True) if k == "gap" and o]
    x_in = GapInputs(te, y_win, y, clean.all(axis=1), bad, row_sig, sigma_g, sigma_d, sa_ok, sb_ok, f_cal[ok], psig[ok])
    choice, p_d2, own_sd, own_cfg = gap_priors(x_in, blind, on, cv_gaps, cfg)
    y = y_win
    departed = 0
    out = y.copy()

    sigma_of_run: dict[int, float] = {}
    for j0, j1 in _windows(te, bad, pairs, cfg.margin_s):
        sl = slice(j0, j1 + 1)
        inw = ok & (pairs.s_a >= te[j0]) & (pairs.s_b <= te[j1])
        w = Window(
            t=te[sl],
            y=y[sl],
            known=known[sl],
            bound=np.where(vib_sig[sl, None] > 0, np.nan, level[sl] - b_t[sl]),  # noise clipped in a burst: no bound
            sig=np.where(vib_sig[sl] > 0, np.maximum(vib_sig[sl], sigma_g), sigma_g),
            sigma_d=sigma_d,
            sigma_g=sigma_g,
            s_a=pairs.s_a[inw],
            s_b=pairs.s_b[inw],
            rotvec=f_cal[inw],
            psig=psig[inw],
            burst=vib_sig[sl] > 0,
            burst_prior_scale=cfg.burst_prior_scale,
            gap=~orig[sl],
            gap_prior_scale=cfg.gap_prior_scale,
            prior_d2=p_d2[sl] if p_d2[sl].any() else None,
            own_sigma_d=own_sd[sl] if np.isfinite(own_sd[sl]).any() else None,
        )
        x, lu = solve_window(w, cfg)
        if choice is not None and choice.departs(w, x, cv_gaps, cfg.gap_beat_cv_departure):  # unlike its context
            w = replace(w, own_sigma_d=own_cfg[sl] if np.isfinite(own_cfg[sl]).any() else None)
            x, lu = solve_window(w, cfg)
            departed += 1
        if vouch_exclude is not None and (inw & vouch_exclude).any():
            v = inw & ~vouch_exclude
            lu = normal_lu(replace(w, s_a=pairs.s_a[v], s_b=pairs.s_b[v], rotvec=f_cal[v], psig=psig[v]), x, cfg)
        rep = ~known[sl] | (vib_sig[sl] > 0)[:, None]
        out[sl][rep] = x[rep]
        for r0, r1 in bad_runs:
            if j0 <= r0 and r1 <= j1:
                sigma_of_run[r0] = integral_sigma(lu, w.t, r0 - j0, r1 - j0)
    repaired = ImuData(te, out, ae)

    theta_new = pair_rotations_of(te, out, sa_ok, sb_ok) if ok.any() else np.zeros((0, 3))
    f_ok = f_cal[ok]
    spans = []
    for r0, r1 in bad_runs:
        t0, t1 = float(te[r0]), float(te[r1])
        kinds = tuple(
            k
            for k, on in (
                ("saturation", satm[r0 : r1 + 1].any()),
                ("dropout", (gap_kind[r0 : r1 + 1] == "dropout").any()),
                ("hole", (gap_kind[r0 : r1 + 1] == "hole").any()),
                ("vibration", (vib_sig[r0 : r1 + 1] > 0).any()),
            )
            if on
        )
        unknown = ~known[r0 : r1 + 1].all(axis=0) | (vib_sig[r0 : r1 + 1] > 0).any()
        axes = "".join(c for c, u in zip("xyz", unknown, strict=True) if u)
        frames = None
        if frame_t is not None and len(frame_t) > 1:
            k = np.flatnonzero((frame_t[1:] >= t0) & (frame_t[:-1] <= t1))
            frames = (int(k[0]), int(k[-1]) + 1) if k.size else None
        over = (sb_ok >= t0) & (sa_ok <= t1)

        def rms(th: np.ndarray, over=over) -> float:
            e = np.linalg.norm(th[over] - f_ok[over], axis=1)
            return math.degrees(math.sqrt(float(np.mean(e**2)))) if e.size else math.nan

        sig = math.degrees(sigma_of_run.get(r0, math.inf))
        good = sig <= cfg.max_sigma_deg
        reason = (
            ""
            if good
            else (
                "no valid frame rotation over it" if not over.any() else f"its rotation is known to ±{sig:.2f} deg only"
            )
        )
        spans.append(
            RepairSpan(t0, t1, kinds, axes, frames, int(over.sum()), sig, rms(theta_raw), rms(theta_new), good, reason)
        )
    report = RepairReport(
        spans=tuple(spans),
        bias_knots=knots,
        bias=off,
        bias_sigma=off_sig,
        bias_removed=bool(cfg.bias and fitted),
        scale=E,
        scale_in_gyro=bool(cfg.misalignment and fitted),
        vision_scale=float(v_scale) if cfg.scale_vision else 1.0,
        gap_beat_scale=None if choice is None else choice.scale,
        gap_beat_departed=departed,
        gyro_noise=sg,
        pairs_used=int(ok.sum()),
        source_index=src,
        skipped=tuple(skipped),
    )
    return repaired, report

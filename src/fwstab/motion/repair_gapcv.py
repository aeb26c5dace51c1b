"""How much a gap's bridge trusts the wing beat against the flow, chosen on the clip's own held-out gyro.

Over a dropout the repair (:mod:`fwstab.motion.repair`) has two sources: the flow's frame rotations, and the wing
beat fitted on the clean gyro each side (:mod:`fwstab.motion.repair_wingbeat`), whose prior's sigma there is the
fit's residual's times ``RepairConfig.wingbeat_gap_prior_scale``. Which one deserves more weight depends on the
clip: on the synthetic clips the flow is better than the beat's extrapolation, on re-rendered real footage
(parallax, a flow several times worse than its fit says) the beat is; one scale for every clip gives away one or
the other (docs/research/gyro-repair.md). The clip can tell: beside each gap that takes a beat, stretches of
clean gyro of the gap's length are hidden (``gap_beat_cv_sep_s`` before and after it, each clear of every
fault by its window; at most ``gap_beat_cv_max_stretches`` a clip, spread over it), bridged as a gap would be
(the beat fitted on the clean gyro around the stretch, the same flow, the same solve) with each scale of
``gap_beat_cv_scales``, and compared with the gyro that was hidden:
:func:`gap_beat_scale` returns the scale whose bridges turn the frame pairs over the stretches closest to what
the hidden gyro says (summed squared rotation error over every stretch of the clip), or None where no stretch
could be tested (the configured scale then stands). The default scales are never looser than the configured one:
the stretches can vouch for the beat, not for the flow inside the gap (a test clip whose 248 ms hole the flow saw
far worse than the stretches beside it lost 9 dB at x16). A held-out stretch cannot show what happens inside the gap
only (a turn the beat knows nothing of, while the flow sees it): so a gap whose own flow rows, under the chosen
scale, depart from the bridge by more than ``gap_beat_cv_departure`` times the held-out stretches' RMS whitened
residual is bridged at the configured scale instead (:meth:`GapChoice.departs`). Pure numpy and the repair's own
window solve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fwstab.motion.repair_solve import RepairConfig, Window, pair_rotations_of, solve_window, window_span
from fwstab.motion.repair_wingbeat import beat_priors, fit_options, fit_wingbeat, set_mean_d2


@dataclass(frozen=True)
class GapInputs:
    """What a window solve needs beside its rows (``repair_imu``'s arrays on the filled sample grid)."""

    t: np.ndarray  # (n,) s
    y: np.ndarray  # (n, 3) the gyro the windows start from (bias-corrected)
    y_fit: np.ndarray  # (n, 3) the gyro the beat is fitted on
    clean: np.ndarray  # (n,) bool: rows whose gyro is trustworthy on every axis
    bad: np.ndarray  # (n,) bool: rows of any fault
    sig: np.ndarray  # (n,) gyro 1-sigma per row
    sigma_g: float
    sigma_d: np.ndarray  # (3,)
    s_a: np.ndarray  # (P,) the valid pairs' read-out times
    s_b: np.ndarray
    rotvec: np.ndarray  # (P, 3) their rotations in the gyro's terms
    psig: np.ndarray  # (P,) their sigmas (scaled)


def _stretches(x: GapInputs, gaps: list[tuple[float, float]], cfg: RepairConfig) -> list[tuple[float, float]]:
    """The held-out stretches: per gap one of its length ``gap_beat_cv_sep_s`` before it and one after it, kept
    where its window (the stretch widened by the margin and the pairs over it) holds no fault row and lies within
    the pairs' span."""
    out = []
    lo_all, hi_all = float(x.s_a.min()), float(x.s_b.max())
    for t0, t1 in gaps:
        length = t1 - t0
        for p0 in (t0 - cfg.gap_beat_cv_sep_s - length, t1 + cfg.gap_beat_cv_sep_s):
            p1 = p0 + length
            w0, w1 = window_span(x.s_a, x.s_b, p0, p1, cfg.margin_s)
            if w0 < lo_all or w1 > hi_all:
                continue
            if x.bad[(x.t >= w0 - cfg.margin_s) & (x.t <= w1 + cfg.margin_s)].any():
                continue
            out.append((p0, p1))
    return out


def _z2(theta: np.ndarray, rotvec: np.ndarray, psig: np.ndarray) -> np.ndarray:
    """``(K,)`` each pair's squared whitened flow residual per axis (``|theta - rotvec|² / psig² / 3``)."""
    return (((theta - rotvec) / psig[:, None]) ** 2).sum(axis=1) / 3.0


def _bridge_errors(x: GapInputs, p0: float, p1: float, scales, cfg: RepairConfig) -> np.ndarray | None:
    """Per scale ``(S, 3)``: the summed squared error (rad²) of the bridged rotation of the frame pairs over the
    stretch ``(p0, p1)`` against the hidden gyro's, the sum of their squared whitened flow residuals against the
    bridge, and their count; None where the beat does not fit there."""
    hide = (x.t > p0) & (x.t < p1)
    if hide.sum() < 2:
        return None
    wb = fit_wingbeat(
        x.t, x.y_fit, x.clean & ~hide, x.sig, (p0, p1), x.sigma_g, inside=False, **fit_options(cfg, "gap")
    )
    if wb is None:
        return None
    lo, hi = window_span(x.s_a, x.s_b, p0, p1, cfg.margin_s)
    j0 = max(0, int(np.searchsorted(x.t, lo, side="right")) - 1)
    j1 = min(len(x.t) - 1, int(np.searchsorted(x.t, hi, side="left")))
    sl = slice(j0, j1 + 1)
    t, h = x.t[sl], hide[sl]
    inw = (x.s_a >= t[0]) & (x.s_b <= t[-1])
    over = inw & (x.s_b >= p0) & (x.s_a <= p1)
    if not over.any():
        return None
    d2 = np.zeros((len(t), 3))
    set_mean_d2(d2, wb, t, np.ones(len(t), bool))
    truth = pair_rotations_of(t, x.y[sl], x.s_a[over], x.s_b[over])
    out = []
    for q in scales:
        own = np.full((len(t), 3), np.nan)
        own[h] = np.minimum(wb.sigma_d * q, x.sigma_d * cfg.gap_prior_scale)
        w = Window(
            t=t,
            y=x.y[sl],
            known=np.repeat(~h[:, None], 3, axis=1),
            bound=np.full((len(t), 3), np.nan),
            sig=x.sig[sl],
            sigma_d=x.sigma_d,
            sigma_g=x.sigma_g,
            s_a=x.s_a[inw],
            s_b=x.s_b[inw],
            rotvec=x.rotvec[inw],
            psig=x.psig[inw],
            gap=h,
            gap_prior_scale=cfg.gap_prior_scale,
            prior_d2=d2,
            own_sigma_d=own,
        )
        sol, _ = solve_window(w, cfg)
        theta = pair_rotations_of(t, sol, x.s_a[over], x.s_b[over])
        z2 = _z2(theta, x.rotvec[over], x.psig[over])
        out.append([float(((theta - truth) ** 2).sum()), float(z2.sum()), float(over.sum())])
    return np.asarray(out)


@dataclass(frozen=True)
class GapChoice:
    """The scale the held-out stretches chose and the RMS whitened flow residual over their pairs under it (what
    a gap like its surroundings shows)."""

    scale: float
    z_ref: float

    def departs(self, w: Window, x: np.ndarray, gaps: list[tuple[float, float]], factor: float) -> bool:
        """Whether the flow rows over any of ``gaps`` inside window ``w`` depart from its bridge ``x (n, 3)`` by
        more than ``factor`` times :attr:`z_ref` (RMS whitened residual): the gap is not like its surroundings."""
        for t0, t1 in gaps:
            if t0 < w.t[0] or t1 > w.t[-1]:
                continue
            over = (w.s_b >= t0) & (w.s_a <= t1)
            if not over.any():
                continue
            theta = pair_rotations_of(w.t, x, w.s_a[over], w.s_b[over])
            z = math.sqrt(float(_z2(theta, w.rotvec[over], w.psig[over]).mean()))
            if z > factor * self.z_ref:
                return True
        return False


def gap_beat_scale(x: GapInputs, gaps: list[tuple[float, float]], cfg: RepairConfig) -> GapChoice | None:
    """The gap beat's prior scale the clip's held-out stretches choose (module docstring): the one of
    ``cfg.gap_beat_cv_scales`` with the least summed error over every stretch beside the gaps ``gaps`` (each
    ``(t0, t1)``, its bounding samples' times), None where no stretch could be bridged."""
    scales = tuple(float(q) for q in cfg.gap_beat_cv_scales)
    if not gaps or not scales or x.s_a.size == 0:
        return None
    total, used = np.zeros((len(scales), 3)), 0
    cand = _stretches(x, gaps, cfg)
    cap = max(1, int(cfg.gap_beat_cv_max_stretches))
    if len(cand) > cap:  # a log with many gaps: a bounded cost, the stretches spread over the clip
        cand = [cand[int(k)] for k in np.linspace(0, len(cand) - 1, cap).round().astype(int)]
    for p0, p1 in cand:
        e = _bridge_errors(x, p0, p1, scales, cfg)
        if e is not None and np.isfinite(e).all():
            total += e
            used += 1
    if used == 0:
        return None
    err = total[:, 0]
    best = float(err.min())
    # ties (within a part in a million) go to the configured scale, then to the stiffest
    tie = [k for k, v in enumerate(err) if v <= best * (1.0 + 1e-6)]
    conf = [k for k in tie if math.isclose(scales[k], cfg.wingbeat_gap_prior_scale)]
    k = conf[0] if conf else min(tie, key=lambda k: scales[k])
    return GapChoice(scales[k], math.sqrt(total[k, 1] / max(total[k, 2], 1.0)))


def gap_priors(x: GapInputs, blind, on, gaps: list[tuple[float, float]], cfg: RepairConfig):
    """The repair's wing-beat priors (:func:`~fwstab.motion.repair_wingbeat.beat_priors` of ``blind`` / ``on``) with
    the gaps' scale the held-out stretches choose: ``(choice, d2, sd, sd_configured)``, ``choice`` None (and both
    sigmas the configured ones) where off (``gap_beat_cv``), nothing was tested or the configured scale won."""
    choice = gap_beat_scale(x, gaps, cfg) if cfg.gap_beat_cv else None
    if choice is not None and choice.scale == cfg.wingbeat_gap_prior_scale:
        choice = None
    scale = None if choice is None else choice.scale
    d2, sd, chosen = beat_priors(x.t, x.y_fit, x.clean, x.sig, x.sigma_g, x.sigma_d, blind, on, cfg, scale)
    return choice, d2, chosen, sd

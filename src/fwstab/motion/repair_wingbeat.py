"""The wing beat around a vibration burst, as the repair's prior mean there (:mod:`fwstab.motion.repair`).

A flapping platform's rotation rate is mostly its wing beat: a few harmonics of a fundamental that drifts slowly
(on the validation clips of the vibration family the fitted beat explains 96-99.9 % of the clean gyro's
variance around each burst, less its trend; between the harmonics the spectrum is 3-4 decades below them).
Inside a vibration burst the gyro's broadband noise (0.1-0.4 rad/s RMS per axis after the carrier is notched and
the rest low-passed) hides that motion from a smoothness prior, but the beat goes on through the burst:
:func:`fit_wingbeat` fits it on the clean gyro each side of the burst together with the burst's own notched
samples (weighted by their noise), and the window's prior then asks only the rest (turbulence, the pilot's
motion) to be smooth: ``D2 (ω - p) ~ N(0, σ_r²)`` in the burst, ``σ_r`` the clean context residual's RMS second
difference (less its white noise) times ``RepairConfig.wingbeat_prior_scale``, at most the smoothness prior's
own in-burst sigma (docs/research/gyro-repair-vibration.md). Over a dropout (``RepairConfig.wingbeat_gaps``) the
beat is fitted on the clean gyro each side only (``inside=False``) and used only when it is a beat: at least
``min_cycles`` periods over the context (a smooth aperiodic swing is fitted well by a slow "beat" too). Over
clipped samples (``RepairConfig.wingbeat_saturation``) likewise, one fit per cluster of clipped rows
(:func:`clipped_clusters`). :func:`beat_priors` turns the fits into the window's prior: each row takes the beat
of its nearest fault only.

Model per axis over the context ``[t0 - context_s, t1 + context_s]`` (``τ = t - t_c``, ``t_c`` its centre):
``p(t) = Σ_h (a_h + a'_h τ) cos(h φ(τ)) + (b_h + b'_h τ) sin(h φ(τ))`` plus a quadratic trend (fitted, not part
of ``p``), ``φ(τ) = 2π (f0 τ + f1 τ² / 2)``: a linear chirp (the beat's drift) with slowly changing amplitudes.
``f0`` starts at the clean context's periodogram peak (with ``inside=False`` on the regular sample grid, the rows
left out as zeros) and ``(f0, f1)`` are refined on a grid by weighted least squares. Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: s, the extent of one cluster of clipped rows that shares a beat fit (:func:`clipped_clusters`)
CLUSTER_S = 0.5


@dataclass(frozen=True)
class Wingbeat:
    """A fitted wing beat: ``evaluate(t) (n, 3)`` rad/s; ``explained``: the share of the clean context's
    variance (less its quadratic trend) the beat explains; ``sigma_d (3,)``: the RMS second difference of the
    clean context's residual (less its white noise), the prior's scale for what is left."""

    t_c: float
    f0: float
    f1: float
    coef: np.ndarray  # (4 H, 3)
    explained: float
    sigma_d: np.ndarray
    span: tuple[float, float]

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        return _basis(np.asarray(t, dtype=np.float64) - self.t_c, self.f0, self.f1, self.coef.shape[0] // 4) @ self.coef


def _basis(tau: np.ndarray, f0: float, f1, harmonics: int) -> np.ndarray:
    """``(n, 4 H)`` the beat's columns at ``tau``; ``(K, n, 4 H)`` for chirp rates ``f1 (K,)``."""
    f1 = np.asarray(f1, dtype=np.float64)
    phi = 2.0 * math.pi * (f0 * tau + 0.5 * f1[..., None] * tau**2)
    cols = []
    for h in range(1, harmonics + 1):
        c, s = np.cos(h * phi), np.sin(h * phi)
        cols += [c, tau * c, s, tau * s]
    return np.stack(cols, axis=-1)


def fit_wingbeat(
    t: np.ndarray,
    g: np.ndarray,
    clean: np.ndarray,
    sig: np.ndarray,
    burst: tuple[float, float],
    sigma_g: float,
    *,
    context_s: float = 0.5,
    harmonics: int = 3,
    f_range: tuple[float, float] = (1.0, 20.0),
    min_explained: float = 0.5,
    inside: bool = True,
    min_cycles: float = 0.0,
    grid: tuple[int, int] = (41, 13),
) -> Wingbeat | None:
    """The wing beat (:class:`Wingbeat`, module docstring) around ``burst = (t0, t1)`` from samples ``t (N,)``,
    ``g (N, 3)`` (the burst's rows notched), ``clean (N,)`` rows whose gyro is trustworthy, ``sig (N,)`` each
    row's 1-sigma (the burst's noise level inside it); ``inside=False``: the span's own rows are left out of
    the fit (a dropout's inserted rows measure nothing); None when the clean context is too short (under a
    50 samples), the beat explains under ``min_explained`` of it or its fundamental completes fewer than
    ``min_cycles`` periods over the context (smooth aperiodic motion is fitted well by a slow "beat" too). ``grid``:
    the points of ``f0`` (within 1 Hz of the peak) and of ``f1`` (-3 ... 3 Hz/s) tried."""
    t0, t1 = burst
    lo, hi = t0 - context_s, t1 + context_s
    ctx = (t >= lo) & (t <= hi)
    use = ctx & (clean | ((t >= t0) & (t <= t1))) if inside else ctx & clean
    cl = ctx & clean
    if cl.sum() < 50:
        return None
    tc = 0.5 * (lo + hi)
    tau = t[use] - tc
    w = 1.0 / np.maximum(sig[use], sigma_g)
    y = g[use]
    trend = np.stack([np.ones_like(tau), tau, tau**2], axis=1)
    # the fundamental's start: the clean context's periodogram peak (trend removed, zero-padded)
    tcl = t[cl] - tc
    tr_cl = np.stack([np.ones_like(tcl), tcl, tcl**2], axis=1)
    r = g[cl] - tr_cl @ np.linalg.lstsq(tr_cl, g[cl], rcond=None)[0]
    period = float(np.median(np.diff(t[cl]))) if cl.sum() > 1 else 0.002
    reg = r
    if not inside:  # on the regular grid, rows left out as zeros: clipped rows missing at every peak, read as
        k = np.round((t[cl] - t[cl][0]) / period).astype(np.int64)  # contiguous, would read the beat high
        reg = np.zeros((int(k[-1]) + 1, 3))
        reg[k] = r
    nfft = 1 << int(math.ceil(math.log2(max(8 * len(reg), 4096))))
    spec = (np.abs(np.fft.rfft(reg * np.hanning(len(reg))[:, None], n=nfft, axis=0)) ** 2).sum(axis=1)
    freqs = np.fft.rfftfreq(nfft, period)
    band = (freqs >= f_range[0]) & (freqs <= f_range[1])
    if not band.any():
        return None
    f_peak = float(freqs[band][np.argmax(spec[band])])
    if (f_peak + 1.0) * (hi - lo) < min_cycles:  # the grid below stays within 1 Hz of the peak
        return None
    best = None
    yw = y * w[:, None]
    tw = trend * w[:, None]
    f1s = np.linspace(-3.0, 3.0, grid[1])
    for f0 in np.linspace(max(f_range[0], f_peak - 1.0), f_peak + 1.0, grid[0]):
        # every chirp rate at once: weighted least squares by the normal equations (well conditioned)
        Aw = np.concatenate(
            [np.broadcast_to(tw, (len(f1s), *tw.shape)), _basis(tau, f0, f1s, harmonics) * w[:, None]], 2
        )
        At = Aw.transpose(0, 2, 1)
        try:
            c = np.linalg.solve(At @ Aw, At @ yw)
        except np.linalg.LinAlgError:
            c = np.stack([np.linalg.lstsq(a, yw, rcond=None)[0] for a in Aw])
        e = ((Aw @ c - yw) ** 2).sum(axis=(1, 2))
        j = int(np.argmin(e))
        if best is None or e[j] < best[0]:
            best = (float(e[j]), f0, float(f1s[j]), c[j])
    assert best is not None
    _, f0, f1, c = best
    A_cl = np.hstack([tr_cl, _basis(tcl, f0, f1, harmonics)])
    res = g[cl] - A_cl @ c
    detr = g[cl] - tr_cl @ c[:3]
    explained = 1.0 - float((res**2).sum()) / max(float((detr**2).sum()), 1e-18)
    if explained < min_explained or f0 * (hi - lo) < min_cycles:
        return None
    # the residual's second differences over contiguous clean rows (its white noise removed)
    idx = np.flatnonzero(cl)
    full = np.zeros((len(t), 3))
    full[idx] = res
    ok3 = cl[2:] & cl[1:-1] & cl[:-2]
    d2 = (full[2:] - 2 * full[1:-1] + full[:-2])[ok3]
    sd = np.sqrt(np.maximum((d2**2).mean(axis=0) - 6 * sigma_g**2, sigma_g**2)) if len(d2) else np.full(3, np.nan)
    return Wingbeat(tc, float(f0), float(f1), c[3:], explained, sd, (lo, hi))


def _nearest(t: np.ndarray, spans: list[tuple[float, float]]) -> np.ndarray:
    """``(n,)`` the index of the span ``[t0, t1]`` nearest each time."""
    d = np.stack([np.maximum(np.maximum(a - t, t - b), 0.0) for a, b in spans])
    return np.argmin(d, axis=0)


def clipped_clusters(t: np.ndarray, clipped: np.ndarray, cluster_s: float = CLUSTER_S):
    """``((t0, t1), rows)`` of the clipped rows ``clipped (n,)`` in clusters of at most ``cluster_s`` (a wing
    beat clips at each of its peaks: one fit serves a few of them)."""
    out, idx = [], np.flatnonzero(clipped)
    while idx.size:
        k = idx[t[idx] <= t[idx[0]] + cluster_s]
        rows = np.zeros(len(t), bool)
        rows[k] = True
        out.append(((float(t[k[0]]), float(t[k[-1]])), rows))
        idx = idx[len(k) :]
    return out


def fit_options(cfg, kind: str) -> dict:
    """:func:`fit_wingbeat`'s settings for a fault of ``kind`` (``"burst"``: its defaults; ``"gap"``, ``"clip"``:
    a periodic beat only, on the context and harmonics of ``cfg``)."""
    if kind == "burst":
        return {}
    gap = kind == "gap"
    return {
        "min_explained": cfg.wingbeat_gap_min_explained,
        "min_cycles": cfg.wingbeat_gap_min_cycles,
        "context_s": cfg.wingbeat_gap_context_s if gap else cfg.wingbeat_clip_context_s,
        "harmonics": cfg.wingbeat_gap_harmonics,
        "grid": (41, 13) if gap else cfg.wingbeat_clip_grid,
    }


def set_mean_d2(d2: np.ndarray, wb: Wingbeat, t: np.ndarray, mine: np.ndarray) -> None:
    """``d2 (n, 3)`` set to the beat's own second differences on the rows ``mine (n,)`` inside its span (the
    first and last row left: they have no neighbour each side)."""
    m = mine & (t >= wb.span[0]) & (t <= wb.span[1])
    m[[0, -1]] = False
    i = np.flatnonzero(m)
    d2[i] = wb.evaluate(t[i - 1]) - 2.0 * wb.evaluate(t[i]) + wb.evaluate(t[i + 1])


def beat_priors(t, y, clean, sig, sigma_g, sigma_d, blind, on, cfg, gap_scale: float | None = None):
    """The repair's prior from the wing beat (:mod:`fwstab.motion.repair`, model 2): ``(d2 (n, 3), sd (n, 3),
    sd_gap (n, 3))``, per row the second difference of the prior's mean (the beat's own, 0 where none) and the
    prior's sigma on the rows of a fault that takes a beat (nan elsewhere: the smoothness prior's); ``sd_gap``:
    the same sigmas with the gaps' beat at ``gap_scale`` times its fit's residual instead of
    ``cfg.wingbeat_gap_prior_scale`` (``sd`` itself where None). ``blind``: ``((t0, t1), rows, kind)`` of every
    vibration burst (``"burst"``: the burst's notched rows in the fit), gap (``"gap"``: left out) and cluster of
    clipped rows (``"clip"``: left out); ``on``: those to fit. Each row takes the beat of its nearest fault only,
    as the beat's own second differences (no step where one fault's rows end and the next one's begin); a fault
    whose fit fails keeps the smoothness prior."""
    n = len(t)
    d2, sd = np.zeros((n, 3)), np.full((n, 3), np.nan)
    alt = sd if gap_scale is None else np.full((n, 3), np.nan)
    if not any(on):
        return d2, sd, alt
    nearest = _nearest(t, [span for span, _, _ in blind])
    for e, ((t0, t1), rows, kind) in enumerate(blind):
        if not on[e]:
            continue
        scale, cap = cfg.wingbeat_prior_scale, cfg.burst_prior_scale
        if kind != "burst":
            gap = kind == "gap"
            scale = cfg.wingbeat_gap_prior_scale if gap else cfg.wingbeat_clip_prior_scale
            cap = cfg.gap_prior_scale if gap else 1.0
        wb = fit_wingbeat(t, y, clean, sig, (t0, t1), sigma_g, inside=kind == "burst", **fit_options(cfg, kind))
        if wb is None:
            continue
        set_mean_d2(d2, wb, t, nearest == e)
        sd[rows] = np.minimum(wb.sigma_d * scale, sigma_d * cap)  # never looser than the prior it replaces
        if gap_scale is not None:
            alt[rows] = np.minimum(wb.sigma_d * (gap_scale if kind == "gap" else scale), sigma_d * cap)
    return d2, sd, alt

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
``min_cycles`` periods over the context (a smooth aperiodic swing is fitted well by a slow "beat" too).

Model per axis over the context ``[t0 - context_s, t1 + context_s]`` (``τ = t - t_c``, ``t_c`` its centre):
``p(t) = Σ_h (a_h + a'_h τ) cos(h φ(τ)) + (b_h + b'_h τ) sin(h φ(τ))`` plus a quadratic trend (fitted, not part
of ``p``), ``φ(τ) = 2π (f0 τ + f1 τ² / 2)``: a linear chirp (the beat's drift) with slowly changing amplitudes.
``f0`` starts at the clean context's periodogram peak and ``(f0, f1)`` are refined on a grid by weighted least
squares. Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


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


def _basis(tau: np.ndarray, f0: float, f1: float, harmonics: int) -> np.ndarray:
    phi = 2.0 * math.pi * (f0 * tau + 0.5 * f1 * tau**2)
    cols = []
    for h in range(1, harmonics + 1):
        c, s = np.cos(h * phi), np.sin(h * phi)
        cols += [c, tau * c, s, tau * s]
    return np.stack(cols, axis=1)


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
) -> Wingbeat | None:
    """The wing beat (:class:`Wingbeat`, module docstring) around ``burst = (t0, t1)`` from samples ``t (N,)``,
    ``g (N, 3)`` (the burst's rows notched), ``clean (N,)`` rows whose gyro is trustworthy, ``sig (N,)`` each
    row's 1-sigma (the burst's noise level inside it); ``inside=False``: the span's own rows are left out of
    the fit (a dropout's inserted rows measure nothing); None when the clean context is too short (under a
    50 samples), the beat explains under ``min_explained`` of it or its fundamental completes fewer than
    ``min_cycles`` periods over the context (smooth aperiodic motion is fitted well by a slow "beat" too)."""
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
    nfft = 1 << int(math.ceil(math.log2(max(8 * cl.sum(), 4096))))
    spec = (np.abs(np.fft.rfft(r * np.hanning(len(r))[:, None], n=nfft, axis=0)) ** 2).sum(axis=1)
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
    for f0 in np.linspace(max(f_range[0], f_peak - 1.0), f_peak + 1.0, 41):
        for f1 in np.linspace(-3.0, 3.0, 13):
            Aw = np.hstack([tw, _basis(tau, f0, f1, harmonics) * w[:, None]])
            try:  # weighted least squares by its normal equations (18 unknowns per axis, well conditioned)
                c = np.linalg.solve(Aw.T @ Aw, Aw.T @ yw)
            except np.linalg.LinAlgError:
                c, *_ = np.linalg.lstsq(Aw, yw, rcond=None)
            e = float(((Aw @ c - yw) ** 2).sum())
            if best is None or e < best[0]:
                best = (e, f0, f1, c)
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

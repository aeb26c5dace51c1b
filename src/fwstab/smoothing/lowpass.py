"""A zero-phase low-pass of the camera path with a steep skirt: a sharp band split between the pilot's motion
and the wing beat.

The exponential smoothers (:mod:`fwstab.smoothing.plain3d`, Gyroflow's) roll off slowly: plain3d with ``τ =
0.25`` s keeps 62 % of a 0.5 Hz maneuver and 1.6 % of a 5 Hz wing beat. The flapping disturbance of these
platforms sits at 3–12 Hz (SPEC 4) and the intended maneuvers below ~1 Hz, so a filter with a steeper skirt
keeps more of the intended motion (less residual in 0.5–1.25 Hz) and removes more of the shake. Measured on
20 validation flights (``docs/research/prior-and-bank.md``): 0.75 Hz, order 2 scores 31.8 dB of ground-truth
attenuation against ``plain3d`` 28.7 and ``gyroflow_default`` 25.8 (calm flights: 29.4 / 24.2 / 25.9).

Method, on SO(3). A path is split into a smooth reference ``s`` that carries the large rotations (plain3d's
forward-backward slerp smoothing applied twice, ``τ = 1 / (2π f_c)``: robust for any rotation, turns of any
size included) and the real camera's small offsets from it in its body frame, ``d_t = log(s_t^-1 ⊗ q_t)``,
where the shake lives. The offsets are low-passed per axis by the Butterworth filter of order ``n`` run forward
and backward (zero phase, response ``H = 1 / (1 + (f / f_c)^{4 n})``), as its symmetric impulse response
(:func:`zero_phase_kernel`), and ``q_virtual = s ⊗ exp(h * d)``. About one fixed axis the response is ``H + (1
- H) P²`` with ``P`` plain3d's: at 0.75 Hz, order 2, 92 % of 0.5 Hz passes and 0.1 % of 5 Hz (−60 dB).

The ends. Past the clip's ends the path is extended by point reflection about the constant-rate motion fitted
to the last third of a period of the cutoff (:func:`extend_path`), not about the end sample as scipy's
``filtfilt`` does: that pins the first and last output frames to the real camera, so an end frame caught at the
top of a wing beat keeps the whole beat and the next frame jumps by it (6–11 degrees on a footage clip). On the
20 validation flights this alone raised the low-pass from 29.5 to 31.8 dB (calm flights 28.0 -> 29.4); the
fit's length was chosen there (calm / all: a third of a period 29.4 / 31.8, a quarter 29.5 / 31.4, a half
28.5 / 31.6, a whole period 23.7 / 29.0; a quadratic fit over half a period 29.5 / 31.4). A constant-rate
turn passes exactly.

The filter assumes uniform frame times (the median interval); on a clip shorter than the kernel (±3.4 s at
0.75 Hz) the kernel is truncated to the clip and renormalised; under 3 frames the path is returned as it is.
Needs the whole path (no :meth:`~fwstab.smoothing.base.Smoother.stream`); the zoom limit scales its correction
(``zoom_limit.toward_real``).

The cutoff per flight (``cutoff_hz="auto"``). No single cutoff suits every flight: one without intended turns
wants a strong prior (0.3–0.5 Hz), a turning one a weaker one (0.75–1.0 Hz); chosen per flight on the ground
truth the cutoff is worth +1.4..+1.7 dB on validation flights (``docs/research/model-gain-bound.md``).
:func:`flight_ratio` measures how much of the path's rotation rate is slow (the intended motion) against fast
(the shake), and :func:`auto_cutoff` maps it to a cutoff by the steps of :data:`AUTO_RULE`, fitted on the 32
training flights (``docs/research/auto-cutoff.md``).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.rotations import qconj, qexp, qlog, qmul, sign_continuous
from fwstab.smoothing.base import Smoother, as_path, forward_backward

#: cutoff frequency (Hz) and order chosen on validation flights (module docstring)
DEFAULT_CUTOFF_HZ = 0.75
DEFAULT_ORDER = 2
#: ``cutoff_hz="auto"``: the cutoff (Hz) of each step of :func:`flight_ratio`, ``((upper bound, Hz), ...)``
#: ascending, the last bound infinite; fitted on training flights (module docstring)
AUTO_RULE: tuple[tuple[float, float], ...] = ((0.123, 0.4), (math.inf, 0.75))
#: s, the time constant of the forward-backward smoother that splits the rate into slow and fast
AUTO_TAU = 0.32
AUTO = "auto"


def flight_ratio(t: np.ndarray, q_real: np.ndarray, tau: float = AUTO_TAU) -> float:
    """The RMS of the path's slow angular rate over the RMS of its fast rate: the body rates between frames
    ``log(q_k^-1 ⊗ q_(k+1)) / Δt_k`` split by the kernel of a forward-backward exponential smoother of time
    constant ``tau`` (``(1 - α)^|n|``, ``α = 1 - e^(-Δt/τ)``; about ``1 / (2π tau)`` = 0.5 Hz), truncated at 8 τ
    and renormalised at the path's ends (a recursive smoother started on the first sample would carry that
    sample, a wing beat's peak, into the slow part). Near 0: the path is shake about a steady heading; above
    ~0.2: intended turns carry a fair share of it. 0 for a path of under 3 frames or one that does not move."""
    t, q = as_path(t, q_real)
    if len(q) < 3:
        return 0.0
    dt = np.diff(t)
    w = qlog(qmul(qconj(q[:-1]), q[1:])) / dt[:, None]  # (N - 1, 3) rad/s, body frame
    step = float(np.median(dt))
    m = int(math.ceil(8.0 * float(tau) / step))
    k = np.exp(-np.abs(np.arange(-m, m + 1)) * step / float(tau))  # (1 - α)^|n|

    def centred(x: np.ndarray) -> np.ndarray:
        return np.convolve(x, k)[m : m + len(w)]

    slow = np.stack([centred(w[:, c]) for c in range(3)], axis=1) / centred(np.ones(len(w)))[:, None]
    fast = float(np.sqrt(((w - slow) ** 2).sum(axis=1).mean()))
    return float(np.sqrt((slow**2).sum(axis=1).mean()) / fast) if fast > 0 else 0.0


def auto_cutoff(t: np.ndarray, q_real: np.ndarray, rule: tuple[tuple[float, float], ...] = AUTO_RULE) -> float:
    """The cutoff (Hz) :data:`AUTO_RULE` (or ``rule``) gives the path's :func:`flight_ratio`."""
    r = flight_ratio(t, q_real)
    return next(hz for bound, hz in rule if r < bound)


def zero_phase_kernel(cutoff_hz: float, order: int, fps: float) -> np.ndarray:
    """The symmetric impulse response ``h (2W + 1,)`` of the digital Butterworth low-pass (bilinear transform,
    ``cutoff_hz`` at sampling rate ``fps``) run forward and backward, truncated to ``±W`` frames
    (16 / (2π f_c) s, where it has decayed to ~1e-5 of its peak) and normalised to unit sum (so a constant
    passes exactly). The pair's response is real, ``|H|² = 1 / (1 + (tan(ω/2) / tan(ω_c/2))^{2n})``: ``h`` is
    its inverse FFT on a grid long enough not to alias (the same taps, to 1e-15, as ``scipy.signal.sosfiltfilt``
    of an impulse through ``butter(order, cutoff, output="sos")``, without scipy's 0.9 s import)."""
    nyq = 0.5 * fps
    if not 0.0 < cutoff_hz < nyq:
        raise InputError(None, f"lowpass cutoff_hz must be in (0, {nyq:g}) Hz at {fps:g} fps, got {cutoff_hz!r}")
    w = max(1, int(math.ceil(16.0 / (2.0 * math.pi * cutoff_hz) * fps)))
    size = 1 << int(math.ceil(math.log2(16 * w)))
    omega = 2.0 * math.pi * np.fft.rfftfreq(size)
    gain = 1.0 / (1.0 + (np.tan(omega / 2.0) / math.tan(math.pi * cutoff_hz / fps)) ** (2 * int(order)))
    h = np.fft.irfft(gain, size)
    h = np.concatenate([h[-w:], h[: w + 1]])
    return h / h.sum()


def end_anchor(q: np.ndarray, fit: int) -> np.ndarray:
    """Where the path heads at its first sample: the value at ``q[0]`` of the constant-rate rotation (a line in
    the tangent space at the middle sample) fitted by least squares to the first ``fit`` samples. A wing beat on
    top averages out; a constant-rate turn is fitted exactly."""
    m = int(min(max(fit, 2), len(q)))
    c = m // 2
    d = qlog(qmul(qconj(q[c])[None], q[:m]))  # (m, 3), small: a fraction of a second of motion
    u = np.arange(m, dtype=np.float64) - c
    coef = np.linalg.lstsq(np.stack([np.ones(m), u], axis=1), d, rcond=None)[0]  # (2, 3): a + b u
    return qmul(q[c], qexp(coef[0] - c * coef[1]))


def extend_path(q: np.ndarray, w: int, fit: int) -> np.ndarray:
    """``q (N, 4)`` extended by ``w <= N - 1`` frames at each end by point reflection about the end anchors
    (:func:`end_anchor`): ``q(-m) = A ⊗ q_m^-1 ⊗ A``, the rotation analogue of ``x(-m) = 2 a - x(m)``. A
    constant-rate turn continues exactly; reflecting about the end sample itself instead (scipy's ``filtfilt``)
    pins the filtered ends to the real camera (module docstring)."""
    a0, a1 = end_anchor(q, fit), end_anchor(q[::-1], fit)
    m = np.arange(w, 0, -1)
    head = qmul(qmul(a0[None], qconj(q[m])), a0[None])
    tail = qmul(qmul(a1[None], qconj(q[len(q) - 1 - m[::-1]])), a1[None])
    return sign_continuous(np.concatenate([head, q, tail], axis=0))


def lowpass_path(
    t: np.ndarray,
    q_real: np.ndarray,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    order: int = DEFAULT_ORDER,
) -> np.ndarray:
    """The zero-phase low-passed path ``(N, 4)`` of ``(t, q_real)`` (module docstring)."""
    t, q = as_path(t, q_real)
    n = len(q)
    if n < 3:
        return q
    dt = float(np.median(np.diff(t)))
    fps = 1.0 / dt
    h = zero_phase_kernel(float(cutoff_hz), int(order), fps)
    w = len(h) // 2
    if w > n - 1:  # a clip shorter than the kernel: truncate it (one reflection per end at most)
        h = h[w - (n - 1) : w + n]
        h, w = h / h.sum(), n - 1
    fit = int(round(fps / (3.0 * float(cutoff_hz))))  # a third of the cutoff's period (0.44 s): several beats
    qe = extend_path(q, w, fit)
    te = t[0] + dt * np.arange(-w, n + w)
    tau = 1.0 / (2.0 * math.pi * float(cutoff_hz))
    ref = forward_backward(te, forward_backward(te, qe, tau), tau)
    d = qlog(qmul(qconj(ref), qe))  # the offsets from the reference, in its body frame: small
    small = np.stack([np.convolve(d[:, c], h, mode="valid") for c in range(3)], axis=1)  # (N, 3)
    out = qmul(ref[w : w + n], qexp(small))
    return out / np.linalg.norm(out, axis=1, keepdims=True)


class LowPass(Smoother):
    """Zero-phase Butterworth low-pass of the path's rotation, cutoff ``cutoff_hz`` (Hz, or ``"auto"``: chosen
    per path by :func:`auto_cutoff`), order ``order``."""

    #: the words a numeric option also takes (:func:`fwstab.methods._check_numbers`)
    WORD_OPTIONS: ClassVar[dict[str, tuple[str, ...]]] = {"cutoff_hz": (AUTO,)}

    def __init__(self, cutoff_hz: float | str = DEFAULT_CUTOFF_HZ, order: int = DEFAULT_ORDER) -> None:
        if cutoff_hz != AUTO and (
            isinstance(cutoff_hz, bool) or not isinstance(cutoff_hz, (int, float)) or not cutoff_hz > 0
        ):
            raise ValueError(f"lowpass cutoff_hz must be a positive number (Hz) or 'auto', got {cutoff_hz!r}")
        if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 8:
            raise ValueError(f"lowpass order must be an integer in 1..8, got {order!r}")
        self.cutoff_hz: float | str = AUTO if cutoff_hz == AUTO else float(cutoff_hz)
        self.order = int(order)

    def cutoff_for(self, t: np.ndarray, q_real: np.ndarray) -> float:
        """The cutoff (Hz) this filter applies to the path ``(t, q_real)``."""
        return auto_cutoff(t, q_real) if self.cutoff_hz == AUTO else float(self.cutoff_hz)

    def smooth(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray:
        return lowpass_path(t, q_real, self.cutoff_for(t, q_real), self.order)

    def __repr__(self) -> str:
        return f"LowPass(cutoff_hz={self.cutoff_hz}, order={self.order})"

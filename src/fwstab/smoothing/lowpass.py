"""A zero-phase Butterworth low-pass of the camera path: a sharp band split between the pilot's motion and the
wing beat.

The exponential smoothers (:mod:`fwstab.smoothing.plain3d`, Gyroflow's) roll off slowly: plain3d with ``τ =
0.25`` s keeps 62 % of a 0.5 Hz maneuver and 1.6 % of a 5 Hz wing beat; this filter at 0.75 Hz, order 2, keeps
83 % and 0.05 %. The flapping disturbance of these platforms sits
at 3–12 Hz (SPEC 4) and the intended maneuvers below ~1 Hz, so a filter with a steeper skirt keeps more of
the intended motion (less residual in 0.5–1.25 Hz) and removes more of the shake. Measured on 20 validation
flights (``reports/diagnosis-12/s9/``): 0.75 Hz, order 2 scored 29.5 dB of ground-truth attenuation against
``plain3d`` 28.7 and ``gyroflow_default`` 25.8 (calm flights: 28.0 / 24.2 / 25.9).

Method, on SO(3). The filter is the Butterworth low-pass of order ``n`` run forward and backward (zero phase,
response ``1 / (1 + (f / f_c)^{4 n})``), as its symmetric impulse response ``h`` (:func:`zero_phase_kernel`),
with odd extension at the clip's ends (scipy's ``filtfilt`` default: the end frames keep the real camera).
A path is split into a smooth reference ``s`` (forward-backward slerp smoothing, ``τ = 1 / (2π f_c)``) that
carries the large rotations, and the real camera's small offsets from it in its body frame, ``d_t = log(s_t^-1
⊗ q_t)``, where the shake lives. The output is ``s_k ⊗ exp(Σ_j h_j log(s_k^-1 s_j)) ⊗ exp((h * d)_k)``: the
reference filtered in the tangent space at each output frame (:func:`local_filter`; the logs unwrapped so that
a turn of more than half a revolution within the kernel stays one line), and the offsets filtered per axis.
About one fixed axis this is exactly the low-pass of the angle (``lp(s) + lp(θ - s) = lp(θ)``, a test); a
constant-rate turn of any speed passes exactly.

The filter assumes uniform frame times (the median interval); on a clip shorter than the kernel (±3.4 s at
0.75 Hz) the kernel is truncated to the clip and renormalised; under 3 frames the path is returned as it is. Needs the whole path (no :meth:`~fwstab.smoothing.base.Smoother.stream`); the zoom
limit scales its correction (``zoom_limit.toward_real``).
"""

from __future__ import annotations

import math

import numpy as np

from fwstab.smoothing.base import Smoother, as_path, forward_backward, qconj, qexp, qlog, qmul

#: cutoff frequency (Hz) and order chosen on validation flights (module docstring)
DEFAULT_CUTOFF_HZ = 0.75
DEFAULT_ORDER = 2


def butterworth_sos(cutoff_hz: float, order: int, fps: float) -> np.ndarray:
    """Second-order sections of the digital Butterworth low-pass (``cutoff_hz`` at sampling rate ``fps``)."""
    from scipy.signal import butter

    nyq = 0.5 * fps
    if not 0.0 < cutoff_hz < nyq:
        raise ValueError(f"lowpass cutoff_hz must be in (0, {nyq:g}) Hz at {fps:g} fps, got {cutoff_hz!r}")
    return butter(int(order), cutoff_hz / nyq, output="sos")


def zero_phase_kernel(cutoff_hz: float, order: int, fps: float, support_s: float | None = None) -> np.ndarray:
    """The symmetric impulse response ``h (2W + 1,)`` of the Butterworth filter run forward and backward,
    truncated to ``±W`` frames (default: 16 / (2π f_c) s, where it has decayed to ~1e-5 of its peak) and
    normalised to unit sum (so a constant passes exactly)."""
    from scipy.signal import sosfiltfilt

    sos = butterworth_sos(cutoff_hz, order, fps)
    support = 16.0 / (2.0 * math.pi * cutoff_hz) if support_s is None else float(support_s)
    w = max(1, int(math.ceil(support * fps)))
    x = np.zeros(8 * w + 1)
    x[4 * w] = 1.0
    h = sosfiltfilt(sos, x, padtype=None)[3 * w : 5 * w + 1]
    return h / h.sum()


def _reflect(idx: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Frame indices folded into ``[0, n)`` by odd reflection about the end frames: ``(index, end)``, where
    ``end`` is the end frame a reflected index mirrors about (``-1``: not reflected)."""
    end = np.full(idx.shape, -1)
    lo, hi = idx < 0, idx > n - 1
    end[lo], end[hi] = 0, n - 1
    out = np.where(lo, -idx, np.where(hi, 2 * (n - 1) - idx, idx))
    return np.clip(out, 0, n - 1), end


def unwrap_outward(d: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(m, 2W + 1, 3)`` of windows centred on their middle element, made continuous going
    outward from it: each principal vector (angle in [0, π]) becomes ``(θ + 2π n) u`` with the ``n`` closest
    to its neighbour towards the centre, so a turn of more than half a revolution within a window stays one
    line instead of wrapping (a fast pan or roll)."""
    d = d.copy()
    c = d.shape[1] // 2
    for order in (range(c + 1, d.shape[1]), range(c - 1, -1, -1)):
        for j in order:
            prev = d[:, j - 1] if j > c else d[:, j + 1]
            th = np.linalg.norm(d[:, j], axis=-1, keepdims=True)
            # a principal vector near a whole turn (θ ≈ 0) has no usable axis: take the neighbour's
            pn = np.linalg.norm(prev, axis=-1, keepdims=True)
            u = np.where(th > 1e-6, d[:, j] / np.maximum(th, 1e-300), prev / np.maximum(pn, 1e-300))
            n = np.round((np.sum(u * prev, axis=-1, keepdims=True) - th) / (2.0 * math.pi))
            d[:, j] = (th + 2.0 * math.pi * n) * u
    return d


def local_filter(q: np.ndarray, h: np.ndarray, chunk: int = 512) -> np.ndarray:
    """``Σ_j h_j d_kj`` per frame ``k`` ``(N, 3)``: the kernel applied to the path's window in the tangent space at
    frame ``k`` (``d_kj = log(q_k^-1 q_j)``, unwrapped outward, odd extension about the end frames). Exact for a
    rotation about one axis; for a path that turns a lot within the kernel the logs stop adding up (BCH terms),
    so it is applied to a smooth reference only (:func:`lowpass_path`)."""
    n, w = len(q), len(h) // 2
    offs = np.arange(-w, w + 1)
    out = np.empty((n, 3))
    for a in range(0, n, chunk):
        k = np.arange(a, min(n, a + chunk))
        j, end = _reflect(k[:, None] + offs[None, :], n)
        d = unwrap_outward(qlog(qmul(qconj(q[k])[:, None, :], q[j])))  # (m, 2W + 1, 3)
        # odd extension about the end frame: d(end) - (d(reflected) - d(end)), read where the window passes it
        at_end = np.clip(np.where(end == 0, -k[:, None], np.where(end > 0, (n - 1) - k[:, None], 0)) + w, 0, 2 * w)
        d_end = np.take_along_axis(d, at_end[..., None], axis=1)
        d = np.where((end >= 0)[..., None], 2.0 * d_end - d, d)
        out[k] = np.einsum("j,mjc->mc", h, d)
    return out


def odd_convolve(x: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The symmetric kernel ``h`` applied along axis 0 of ``x (N, C)`` with odd extension about the ends."""
    w = len(h) // 2
    xp = np.pad(x, ((w, w), (0, 0)), mode="reflect", reflect_type="odd")
    return np.stack([np.convolve(xp[:, c], h, mode="valid") for c in range(x.shape[1])], axis=1)


def lowpass_path(
    t: np.ndarray,
    q_real: np.ndarray,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    order: int = DEFAULT_ORDER,
    chunk: int = 512,
) -> np.ndarray:
    """The zero-phase low-passed path ``(N, 4)`` of ``(t, q_real)`` (module docstring). Memory: ``chunk``
    frames' windows at a time."""
    t, q = as_path(t, q_real)
    n = len(q)
    if n < 3:
        return q
    fps = 1.0 / float(np.median(np.diff(t)))
    h = zero_phase_kernel(float(cutoff_hz), int(order), fps)
    w = len(h) // 2
    if w > n - 1:  # a clip shorter than the kernel: truncate it (one reflection per end at most)
        h = h[w - (n - 1) : w + n]
        h = h / h.sum()
    ref = forward_backward(t, q, 1.0 / (2.0 * math.pi * float(cutoff_hz)))
    small = odd_convolve(qlog(qmul(qconj(ref), q)), h)  # the offsets from the reference, in its body frame
    out = qmul(qmul(ref, qexp(local_filter(ref, h, chunk))), qexp(small))
    return out / np.linalg.norm(out, axis=1, keepdims=True)


class LowPass(Smoother):
    """Zero-phase Butterworth low-pass of the path's rotation, cutoff ``cutoff_hz`` (Hz), order ``order``."""

    def __init__(self, cutoff_hz: float = DEFAULT_CUTOFF_HZ, order: int = DEFAULT_ORDER) -> None:
        if isinstance(cutoff_hz, bool) or not isinstance(cutoff_hz, (int, float)) or not cutoff_hz > 0:
            raise ValueError(f"lowpass cutoff_hz must be a positive number (Hz), got {cutoff_hz!r}")
        if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 8:
            raise ValueError(f"lowpass order must be an integer in 1..8, got {order!r}")
        self.cutoff_hz, self.order = float(cutoff_hz), int(order)

    def smooth(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray:
        return lowpass_path(t, q_real, self.cutoff_hz, self.order)

    def __repr__(self) -> str:
        return f"LowPass(cutoff_hz={self.cutoff_hz}, order={self.order})"

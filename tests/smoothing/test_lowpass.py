"""The zero-phase Butterworth low-pass of a camera path (:mod:`fwstab.smoothing.lowpass`), with real numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from fwstab.errors import InputError
from fwstab.geometry.rotations import qangle_between, qexp, qlog, qmul
from fwstab.smoothing.lowpass import LowPass, lowpass_path, zero_phase_kernel

FPS = 60.0


def _t(n: int) -> np.ndarray:
    return np.arange(n) / FPS + 0.005


def _axis_path(angle: np.ndarray, axis=(0.0, 1.0, 0.0)) -> np.ndarray:
    return qexp(angle[:, None] * np.asarray(axis)[None, :])


def test_kernel_is_the_forward_backward_butterworth_response():
    """Unit sum, symmetric, and its frequency response is |H|^2 = 1 / (1 + (f / fc)^(4n)) (the Butterworth
    magnitude squared: one pass each way): -6.02 dB at the cutoff, about -33 dB at 5 Hz for fc 0.75, n 2."""
    h = zero_phase_kernel(0.75, 2, FPS)
    assert abs(h.sum() - 1.0) < 1e-12 and np.allclose(h, h[::-1], atol=1e-12)
    w = len(h) // 2
    for f in (0.2, 0.75, 5.0):
        resp = float(np.sum(h * np.cos(2 * math.pi * f * np.arange(-w, w + 1) / FPS)))
        want = 1.0 / (1.0 + (f / 0.75) ** 4)
        assert abs(resp - want) < 2e-3, (f, resp, want)


@pytest.mark.parametrize(("fc", "order", "fps"), [(0.75, 2, 60.0), (0.5, 2, 30.0), (2.0, 4, 120.0), (0.75, 2, 59.94)])
def test_kernel_equals_scipy_forward_backward_butterworth(fc, order, fps):
    """The FFT-built kernel has the taps of scipy's ``sosfiltfilt`` of an impulse through ``butter`` (what it
    replaced, to keep scipy.signal's import out of the model's start-up)."""
    from scipy.signal import butter, sosfiltfilt

    h = zero_phase_kernel(fc, order, fps)
    w = len(h) // 2
    assert w == math.ceil(16.0 / (2.0 * math.pi * fc) * fps)
    x = np.zeros(8 * w + 1)
    x[4 * w] = 1.0
    ref = sosfiltfilt(butter(order, fc / (0.5 * fps), output="sos"), x, padtype=None)[3 * w : 5 * w + 1]
    assert np.abs(h - ref / ref.sum()).max() < 1e-14


@pytest.mark.parametrize("f", [0.2, 0.5, 0.75, 1.0, 2.0, 3.0, 5.0])
def test_single_axis_response_is_butterworth_plus_the_reference_leak(f):
    """About one fixed axis rotations commute and the path's angle is filtered like a signal: the gain of a
    sinusoid (away from the ends) is ``H + (1 - H) P^2`` (the offsets from the twice-plain3d reference through
    the Butterworth pair ``H = 1 / (1 + (f / fc)^4)``, the reference ``P = 1 / (1 + (f / fc)^2)`` left as it
    is). Measured: 0.999 at 0.2 Hz, 0.914 at 0.5, 0.625 at the 0.75 Hz cutoff, 0.034 at 2 Hz, -60 dB at 5 Hz."""
    t = _t(1200)
    x = math.radians(2.0) * np.sin(2 * math.pi * f * t)
    out = qlog(lowpass_path(t, _axis_path(x), 0.75, 2))
    mid = slice(300, 900)
    gain = np.sqrt(np.mean(out[mid, 1] ** 2) / np.mean(x[mid] ** 2))
    H, P = 1.0 / (1.0 + (f / 0.75) ** 4), 1.0 / (1.0 + (f / 0.75) ** 2)
    assert abs(gain - (H + (1 - H) * P * P)) < 2e-3, (f, gain)
    assert np.max(np.abs(out[:, [0, 2]])) < 1e-12  # nothing leaks to the other axes
    if f >= 5.0:
        assert 20 * math.log10(gain) < -55


def test_the_ends_are_not_pinned_to_the_real_camera():
    """A clip that starts and ends at the top of a 3 deg wing beat: scipy's filtfilt (odd reflection about the
    end sample, padded over the whole clip) keeps the full 3 deg on the first and last frames; the extension about the
    fitted motion leaves < 0.5
    deg there, and the output's largest frame-to-frame step is under a fifth of filtfilt's."""
    t = _t(241)
    beat = math.radians(3.0) * np.cos(2 * math.pi * 7.5 * (t - t[0]))  # +3 deg at both ends
    out = np.degrees(qlog(lowpass_path(t, _axis_path(beat)))[:, 1])
    ref = np.degrees(sosfiltfilt(butter(2, 0.75 / 30.0, output="sos"), beat, padlen=240))  # odd about the ends
    assert abs(ref[0]) > 2.9 and abs(ref[-1]) > 2.9
    assert abs(out[0]) < 0.5 and abs(out[-1]) < 0.5
    assert np.max(np.abs(np.diff(out))) < 0.2 * np.max(np.abs(np.diff(ref)))


def test_constant_rate_turns_pass_exactly_with_no_wrap_around():
    """Three full turns of yaw at 270 deg/s (with pitch shake on top): no 2π wrap (the turn is carried by the
    slerp reference; only small offsets are filtered), and a constant-rate rotation passes exactly (1e-4 rad;
    1.4e-5 measured: the reference's start-up transient, 3.4 s outside the clip). With a 2 deg, 8 Hz pitch
    shake on it the output stays within 0.1 deg of the turn away from the ends (0.045 measured) and within
    0.6 deg at the ends (0.46), where the fitted extension cannot fully tell the beat's phase."""
    t = _t(240)
    turn = _axis_path(np.radians(270.0) * (t - t[0]))
    assert np.max(qangle_between(lowpass_path(t, turn), turn)) < 1e-4
    shake = _axis_path(np.radians(2.0) * np.sin(2 * math.pi * 8.0 * t), axis=(1.0, 0.0, 0.0))
    shaky = qmul(turn, shake)
    out = lowpass_path(t, shaky)
    assert np.degrees(np.max(qangle_between(out, turn)[30:-30])) < 0.1
    assert np.degrees(np.max(qangle_between(out, turn))) < 0.6


def test_lowpass_is_invariant_to_the_world_frame():
    t = _t(300)
    rng = np.random.default_rng(3)
    q = qexp(np.cumsum(rng.normal(scale=0.02, size=(300, 3)), axis=0))
    g = qexp(np.array([0.3, -1.2, 0.7]))
    sm = LowPass()
    a, b = sm.corrections(t, q), sm.corrections(t, qmul(g[None], q))
    assert np.max(qangle_between(a, b)) < 1e-9


def test_short_and_degenerate_paths_and_bad_parameters():
    t = _t(20)  # shorter than the kernel: truncated, still unit-gain and finite
    q = _axis_path(np.radians(5.0) * np.sin(2 * math.pi * 6.0 * t))
    out = LowPass().smooth(t, q)
    assert out.shape == (20, 4) and np.all(np.isfinite(out))
    assert np.degrees(np.max(np.abs(qlog(out)[:, 1]))) < 5.0
    assert np.allclose(LowPass().smooth(t[:2], q[:2]), q[:2])
    with pytest.raises(InputError, match="cutoff_hz must be in"):
        LowPass(40.0).smooth(_t(100), _axis_path(np.zeros(100)))
    with pytest.raises(ValueError, match="positive number"):
        LowPass(0.0)
    with pytest.raises(ValueError, match="order must be an integer"):
        LowPass(order=2.5)

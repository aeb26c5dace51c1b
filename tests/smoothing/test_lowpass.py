"""The zero-phase Butterworth low-pass of a camera path (:mod:`fwstab.smoothing.lowpass`), with real numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from fwstab.smoothing.base import qangle_between, qexp, qlog, qmul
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


def test_single_axis_path_is_the_angle_low_passed():
    """About one fixed axis rotations commute: the path's angle is filtered like a signal. A 0.2 Hz, 20 deg
    maneuver passes within 1 %; a 5 Hz, 3 deg wing beat drops by > 30 dB; away from the ends the angle equals
    scipy's sosfiltfilt of the angle to 1e-3 deg."""
    t = _t(600)
    slow = math.radians(20) * np.sin(2 * math.pi * 0.2 * t)
    beat = math.radians(3) * np.sin(2 * math.pi * 5.0 * t)
    out = lowpass_path(t, _axis_path(slow + beat), 0.75, 2)
    ang = qlog(out)[:, 1]
    mid = slice(120, 480)
    resid = ang - slow
    beat_left = np.sqrt(np.mean(resid[mid] ** 2)) / np.sqrt(np.mean(beat[mid] ** 2))
    assert 20 * math.log10(beat_left) < -30, beat_left
    ref = sosfiltfilt(butter(2, 0.75 / 30.0, output="sos"), slow + beat, padlen=599)  # long odd padding
    assert np.max(np.abs(np.degrees(ang[mid] - ref[mid]))) < 1e-3


def test_constant_rate_turns_pass_exactly_with_no_wrap_around():
    """Three full turns of yaw at 270 deg/s (with pitch shake on top): no 2π wrap in the filter (it works in the
    tangent space at each frame), and a constant-rate rotation is a line there, which the symmetric kernel and
    the odd extension at the ends keep exactly: the shake-free turn comes back to 1e-9 rad. With a 2 deg, 8 Hz
    pitch shake on it the output stays within 0.25 deg of the turn away from the ends (0.14 measured; the
    shake's offsets are filtered in the smooth reference's body frame, where the turn does not mix into them);
    the end frames are pinned to the real camera by the odd extension (as scipy's filtfilt is), so there the
    error is the shake's own value then (1.1 deg), never more than its 2 deg amplitude."""
    t = _t(240)
    turn = _axis_path(np.radians(270.0) * (t - t[0]))
    assert np.max(qangle_between(lowpass_path(t, turn), turn)) < 1e-9
    shake = _axis_path(np.radians(2.0) * np.sin(2 * math.pi * 8.0 * t), axis=(1.0, 0.0, 0.0))
    shaky = qmul(turn, shake)
    out = lowpass_path(t, shaky)
    assert np.degrees(np.max(qangle_between(out, turn)[30:-30])) < 0.25
    assert np.degrees(np.max(qangle_between(out, turn))) < 2.0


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
    with pytest.raises(ValueError, match="cutoff_hz must be in"):
        LowPass(40.0).smooth(_t(100), _axis_path(np.zeros(100)))
    with pytest.raises(ValueError, match="positive number"):
        LowPass(0.0)
    with pytest.raises(ValueError, match="order must be an integer"):
        LowPass(order=2.5)


def test_long_clip_in_chunks_equals_one_chunk():
    t = _t(1500)
    rng = np.random.default_rng(0)
    q = qexp(np.cumsum(rng.normal(scale=0.03, size=(1500, 3)), axis=0))
    a = lowpass_path(t, q, chunk=100)
    b = lowpass_path(t, q, chunk=4096)
    assert np.max(qangle_between(a, b)) < 1e-12

"""The low-pass's cutoff chosen per flight (``cutoff_hz="auto"``, :mod:`fwstab.smoothing.lowpass`), with real
numbers: the slow-to-fast rate ratio of constructed paths against its closed form, and the cutoff it picks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwstab.geometry.rotations import qangle_between, qexp, qmul
from fwstab.smoothing.lowpass import AUTO_RULE, AUTO_TAU, LowPass, auto_cutoff, flight_ratio, lowpass_path

FPS = 60.0
T = np.arange(600) / FPS + 0.005  # 10 s


def _path(turn_deg: float, turn_hz: float, shake_deg: float, shake_hz: float = 8.0) -> np.ndarray:
    """A yaw maneuver ``turn_deg sin(2π turn_hz t)`` with a pitch wing beat ``shake_deg sin(2π shake_hz t)``."""
    yaw = np.radians(turn_deg) * np.sin(2 * math.pi * turn_hz * T)
    pitch = np.radians(shake_deg) * np.sin(2 * math.pi * shake_hz * T)
    return qmul(qexp(yaw[:, None] * np.array([0.0, 1.0, 0.0])), qexp(pitch[:, None] * np.array([1.0, 0.0, 0.0])))


def _expected_ratio(turn_deg: float, turn_hz: float, shake_deg: float, shake_hz: float = 8.0) -> float:
    """The ratio's closed form for two sines on separate axes: the kernel ``(1 - α)^|n|`` normalised to unit sum
    is the forward-backward exponential smoother, response ``H = α² / |1 - (1 - α) e^{-iω}|²`` (``α = 1 -
    e^{-Δt/τ}``, ``ω = 2π f Δt``); the rates' amplitudes are ``2 sin(ω/2) / Δt`` times the angle's."""
    dt = 1.0 / FPS
    a = -math.expm1(-dt / AUTO_TAU)

    def h(f: float) -> float:
        w = 2 * math.pi * f * dt
        return a**2 / abs(1 - (1 - a) * complex(math.cos(w), -math.sin(w))) ** 2

    r1 = np.radians(turn_deg) * 2 * math.sin(math.pi * turn_hz * dt) / dt
    r2 = np.radians(shake_deg) * 2 * math.sin(math.pi * shake_hz * dt) / dt
    slow = math.hypot(h(turn_hz) * r1, h(shake_hz) * r2)
    fast = math.hypot((1 - h(turn_hz)) * r1, (1 - h(shake_hz)) * r2)
    return slow / fast


@pytest.mark.parametrize("turn_deg,turn_hz,shake_deg", [(20.0, 0.2, 1.0), (5.0, 0.3, 1.5), (30.0, 0.5, 0.5)])
def test_the_ratio_matches_its_closed_form(turn_deg, turn_hz, shake_deg):
    """Within 3 % of the closed form (the kernel's truncation, the ends and the small cross terms of the rotation
    vectors of two axes are what it leaves out). A recursive smoother started on the first sample (a wing
    beat's peak rate here) reads 0.118 where 0.095 is right in the second case."""
    got = flight_ratio(T, _path(turn_deg, turn_hz, shake_deg))
    assert got == pytest.approx(_expected_ratio(turn_deg, turn_hz, shake_deg), rel=0.03)


def test_a_steady_flight_gets_the_strong_cutoff_and_a_turning_one_the_weak():
    steady = _path(turn_deg=2.0, turn_hz=0.2, shake_deg=1.5)  # shake about a steady heading
    turning = _path(turn_deg=30.0, turn_hz=0.3, shake_deg=1.0)
    (_, strong), (_, weak) = AUTO_RULE[0], AUTO_RULE[-1]
    assert flight_ratio(T, steady) < AUTO_RULE[0][0] < flight_ratio(T, turning)
    assert auto_cutoff(T, steady) == strong and auto_cutoff(T, turning) == weak
    assert strong < weak
    for q, hz in ((steady, strong), (turning, weak)):
        auto = LowPass("auto")
        assert auto.cutoff_for(T, q) == hz
        assert np.max(qangle_between(auto.smooth(T, q), lowpass_path(T, q, hz))) < 1e-12
    assert LowPass(0.6).cutoff_for(T, steady) == 0.6


def test_the_ratio_is_invariant_to_the_world_frame_and_degenerate_paths_get_the_first_step():
    q = _path(10.0, 0.3, 1.0)
    g = qexp(np.array([0.3, -1.2, 0.7]))
    assert flight_ratio(T, qmul(g[None], q)) == pytest.approx(flight_ratio(T, q), rel=1e-9)
    still = np.tile([1.0, 0.0, 0.0, 0.0], (50, 1))
    assert flight_ratio(T[:50], still) == 0.0 and flight_ratio(T[:2], q[:2]) == 0.0
    assert auto_cutoff(T[:50], still) == AUTO_RULE[0][1]
    with pytest.raises(ValueError, match="or 'auto'"):
        LowPass("automatic")


def test_the_method_option_takes_auto_and_names_the_word_in_its_error():
    from hydra import compose, initialize_config_module

    from fwstab.errors import InputError
    from fwstab.methods import build_method

    with initialize_config_module("fwstab.conf", version_base="1.3"):
        auto = compose("stabilize", overrides=["method=lowpass", "method.cutoff_hz=auto"])
        bad = compose("stabilize", overrides=["method=lowpass", "method.cutoff_hz=fast"])
    assert build_method(auto.method).smoother.cutoff_hz == "auto"
    with pytest.raises(InputError, match=r"method\.cutoff_hz must be a number or 'auto', got 'fast'"):
        build_method(bad.method)


def test_a_models_lowpass_prior_takes_auto_as_the_method_does():
    from fwstab.training.windows import prior_path

    q = _path(turn_deg=2.0, turn_hz=0.2, shake_deg=1.5)
    got = prior_path("lowpass", T, q, cutoff_hz="auto")
    assert np.max(qangle_between(got, LowPass("auto").smooth(T, q))) < 1e-12
    assert np.max(qangle_between(got, lowpass_path(T, q, 0.75))) > 1e-3  # the strong cutoff, not the default

"""A drifting or stepped clock of the whole-flight sync against the best constant one
(:func:`fwstab.motion.clock_check.constant_gain`) on constructed data: an IMU logging a flapping flight's body
rate (a 4 Hz wing beat over slower turns) through a known clock, the flow's rotation of every frame pair in
two bands, seeing only 0.3x of the rotation (a smoothed CRF 40 flow sees 0.15-0.7x) with noise."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from _shared import wingbeat_rate
from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul
from fwstab.imu.clock import ClockModel
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import integrate_gyro
from fwstab.motion.clock_check import MIN_GAIN, constant_gain

FPS, RATE, BEAT = 60.0, 1000.0, 0.25  # the wing beat's period (s)


def _rate(t: np.ndarray) -> np.ndarray:
    return wingbeat_rate(t, BEAT)


def _scene(truth: ClockModel, gain: float, noise: float, seed: int = 0):
    """The IMU and two bands per frame pair (4 s): read-out times (video clock) and the flow's rotations, ``gain``
    x the true ones plus white noise of ``noise`` rad."""
    ti = np.arange(-1.0, 6.0, 1.0 / RATE)
    imu = ImuData(ti, _rate(truth.to_video(ti)))
    tv = np.arange(-0.5, 5.0, 2e-4)
    q = torch.as_tensor(integrate_gyro(tv, _rate(tv)))
    frames = np.arange(0.0, 4.0, 1.0 / FPS)
    rows = np.array([0.0025, 0.0075])
    s_a, s_b = (frames[:-1, None] + rows[None]).ravel(), (frames[1:, None] + rows[None]).ravel()
    ia, ib = np.searchsorted(tv, s_a - 1e-9), np.searchsorted(tv, s_b - 1e-9)
    rv = quat_log(quat_mul(quat_conj(q[ia]), q[ib])).numpy() * gain
    rv = rv + np.random.default_rng(seed).normal(0.0, noise, rv.shape)
    return imu, tv[ia], tv[ib], rv


SEARCH = (-0.5, 0.5)


@pytest.mark.parametrize(
    "false",
    [
        ClockModel((0.040 - BEAT, 0.040 + BEAT), 0.0, (1.9,), 0.0),  # a step between two aliases
        ClockModel((0.040 + BEAT,), 0.004, (), 0.0),  # a drift through one
    ],
    ids=["step", "drift"],
)
def test_a_false_clock_on_a_low_gain_flow_loses_to_the_constant(false):
    """A step between two wing-beat aliases, or a drift through one (4000 ppm), on a constant clock: -17 and -26
    nats against the constant, which the whole clip puts in the truth's basin (1 ms off at 0.3x)."""
    imu, s_a, s_b, rv = _scene(ClockModel((0.040,)), 0.3, 0.002)
    gain, const = constant_gain(imu, s_a, s_b, rv, false, SEARCH)
    assert const.offset == pytest.approx(0.040, abs=2e-3)
    assert gain < 0.0 < MIN_GAIN, gain


@pytest.mark.parametrize("gain", [1.0, 0.3])
def test_a_true_step_wins_over_every_constant(gain):
    """A step of 120 ms at 1.9 s: 386 nats over the best constant with the whole rotation seen, 99 at 0.3x."""
    truth = ClockModel((0.040, 0.040 + 0.12), 0.0, (1.9,), 0.0)
    imu, s_a, s_b, rv = _scene(truth, gain, 0.002)
    nats, _ = constant_gain(imu, s_a, s_b, rv, truth, SEARCH)
    assert nats > 4 * MIN_GAIN, nats


def test_too_few_covered_samples_keep_the_clock():
    imu, s_a, s_b, rv = _scene(ClockModel((0.040,)), 1.0, 0.0)
    far = ClockModel((5.0, 5.1), 0.0, (1.0,), 0.0)  # every sample off the log
    assert constant_gain(imu, s_a[:4], s_b[:4], rv[:4], far, SEARCH) == (float("inf"), None)


def test_a_false_step_from_the_windows_gives_way_to_the_constant(synthetic_clip, monkeypatch):
    """A clean 8 s flight whose later windows' offsets are all moved a wing beat on (as a weak flow's windows
    can lie in another basin): the window fit finds a step there (+250 ms), which the pairs do not support (-1131
    nats against the constant); the sync's result is the constant, at the single offset of every pair (CHECK
    off: the step)."""
    import fwstab.motion.clock_sync as cs
    from fwstab.data import Clip
    from fwstab.data.source import load_source
    from fwstab.stabilize.autosync import whole_flight
    from fwstab.synth.generate import ClipSpec, VideoConfig

    d = synthetic_clip(ClipSpec("pan", 21, VideoConfig(width=320, height=180, fps=30.0, duration_s=8.0)))
    real = cs.fit_windows

    def shifted(t, offset, sigma, prior=None, **kw):
        o = np.array(offset, dtype=np.float64)
        o[len(o) // 2 :] += BEAT
        return real(t, o, sigma, prior, **kw)

    monkeypatch.setattr(cs, "fit_windows", shifted)
    truth = Clip.load(d).gt().time_offset
    got = []
    for check in (False, True):
        monkeypatch.setattr(cs, "CHECK", check)
        got.append(whole_flight(load_source(d), 10.0, 300))
    assert not got[0].model.is_constant, got[0].kind
    assert got[1].kind == "constant" and abs(got[1].model.offsets[0] - truth) < 3e-4, (got[1].kind, truth)

"""The stepped or drifting clock's final estimate (:mod:`fwstab.motion.clock_refine`) on constructed data: an IMU
logging a known rate through a known clock (drift and a step), band samples of every frame pair with exact
(or amplitude-scaled) rotations; the segment offsets and the drift come back from a first model that is off
by tenths of a millisecond and has no drift."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul
from fwstab.imu.clock import ClockModel
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import integrate_gyro
from fwstab.motion.clock_refine import refine_clock, segment_of
from fwstab.motion.clock_steps import ClockStep

FPS, RATE = 60.0, 1000.0


def _rate(t: np.ndarray) -> np.ndarray:
    """A non-periodic body rate with jitter (rad/s) on the video clock."""
    return np.stack(
        [
            0.5 * np.sin(2.1 * t) + 0.15 * np.sin(2 * np.pi * 11.0 * t + 1),
            0.4 * np.cos(3.7 * t) + 0.12 * np.sin(2 * np.pi * 17.0 * t),
            0.3 * np.sin(1.3 * t + 2 * np.sin(0.7 * t)) + 0.1 * np.cos(2 * np.pi * 23.0 * t),
        ],
        -1,
    )


def _scene(model: ClockModel, gain=(1.0, 1.0, 1.0)):
    """The IMU, and two bands per frame pair (4 s): read-out times on the video clock and the flow's rotations
    (exact, scaled per axis by ``gain``: a flow that sees part of the rotation)."""
    ti = np.arange(-1.0, 6.0, 1.0 / RATE)
    imu = ImuData(ti, _rate(model.to_video(ti)))
    tv = np.arange(-0.5, 5.0, 2e-4)
    q = torch.as_tensor(integrate_gyro(tv, _rate(tv)))
    frames = np.arange(0.0, 4.0, 1.0 / FPS)
    rows = np.array([0.0025, 0.0075])  # the two bands' read-out delays (a 10 ms rolling shutter)
    s_a = (frames[:-1, None] + rows[None]).ravel()
    s_b = (frames[1:, None] + rows[None]).ravel()
    ia, ib = np.searchsorted(tv, s_a - 1e-9), np.searchsorted(tv, s_b - 1e-9)
    rv = quat_log(quat_mul(quat_conj(q[ia]), q[ib])).numpy() * np.asarray(gain)
    return imu, tv[ia], tv[ib], rv


def _step(model: ClockModel) -> ClockStep:
    T = model.step_t_video()[0]
    return ClockStep(int(T * FPS), model.steps[0], T, model.step_sizes[0])


def _frame_error(model: ClockModel, truth: ClockModel) -> float:
    """Worst error (s) over the video of the sample the model puts at each time, away from the step."""
    tv = np.arange(0.05, 3.95, 1e-3)
    T = truth.step_t_video()[0]
    keep = np.abs(tv - T) > 0.35
    return float(np.nanmax(np.abs(truth.to_video(model.to_imu(tv[keep])) - tv[keep])))


@pytest.mark.parametrize("size", [0.12, -0.09])
@pytest.mark.parametrize("gain", [(1.0, 1.0, 1.0), (0.6, 0.8, 0.7)], ids=["exact", "flow-sees-less"])
def test_segment_offsets_and_drift_are_refitted_on_the_bands(size, gain):
    truth = ClockModel((0.040, 0.040 + size), 1500e-6, (1.9,), 0.0)
    imu, s_a, s_b, rv = _scene(truth, gain)
    # the windows' first model: each segment off by tenths of a ms, no drift found
    first = ClockModel((0.0406 + 0.0015, 0.040 + size + 0.0037), 0.0, (1.9,), 0.0)
    assert _frame_error(first, truth) > 2e-3
    got = refine_clock(imu, s_a, s_b, rv, first, [_step(first)], with_drift=False)
    assert got is not None
    model, steps = got
    assert model.drift == pytest.approx(1500e-6, abs=40e-6)
    np.testing.assert_allclose(model.offsets, truth.offsets, atol=1e-4)
    assert _frame_error(model, truth) < 1e-4
    # the step keeps its video time; its IMU time and size follow the new offsets
    assert steps[0].t_video == pytest.approx(_step(first).t_video)
    assert steps[0].size == pytest.approx(size, abs=1e-4) and model.steps == (steps[0].t_imu,)


def test_a_clock_without_drift_gets_none():
    truth = ClockModel((0.040, 0.160), 0.0, (1.9,), 0.0)
    imu, s_a, s_b, rv = _scene(truth, (0.7, 0.7, 0.7))
    first = ClockModel((0.0405, 0.1595), 0.0, (1.9,), 0.0)
    model, _ = refine_clock(imu, s_a, s_b, rv, first, [_step(first)], with_drift=False)
    assert model.drift == 0.0
    np.testing.assert_allclose(model.offsets, truth.offsets, atol=5e-5)


def test_a_segment_the_log_does_not_reach_keeps_the_first_model():
    """The log ends at 1.5 s (IMU clock), before the step: the second segment's pieces have no IMU sample and are
    left out; the first segment and the drift are refitted on its own pieces, the second keeps its offset (at the
    middle of its video span)."""
    truth = ClockModel((0.040, 0.160), 1500e-6, (1.9,), 0.0)
    imu, s_a, s_b, rv = _scene(truth)
    first = ClockModel((0.0421, 0.1637), 0.0, (1.9,), 0.0)
    short = ImuData(imu.t[imu.t < 1.5], imu.gyro[imu.t < 1.5])
    got = refine_clock(short, s_a, s_b, rv, first, [_step(first)], with_drift=False)
    assert got is not None
    model, _ = got
    assert model.offsets[0] == pytest.approx(0.040, abs=1e-4)
    assert model.drift == pytest.approx(1500e-6, abs=100e-6)
    mid = np.array([0.5 * (_step(first).t_video + 0.5 * (s_a[-1] + s_b[-1]))])
    assert abs(model.to_imu(mid)[0] - first.to_imu(mid)[0]) < 1e-6


def test_a_segment_too_short_to_refit_keeps_its_offset_where_it_is():
    """A step 0.4 s before the end: that segment has one piece, too few for its own intercept, while the first
    segment's pieces find the drift (1500 ppm) the first model lacks. The short segment keeps its offset at its
    own time (0.25 ms off the truth at its middle, as in the first model), not its intercept at ``t_ref``, which
    would move it by the drift times 3.8 s (5.7 ms)."""
    truth = ClockModel((0.040, 0.160), 1500e-6, (3.6,), 0.0)
    imu, s_a, s_b, rv = _scene(truth)
    first = ClockModel((0.040 + 1500e-6 * 1.8, 0.160 + 1500e-6 * 3.8), 0.0, (3.6 - 0.0427,), 0.0)
    model, _ = refine_clock(imu, s_a, s_b, rv, first, [_step(first)], with_drift=False)
    assert model.drift == pytest.approx(1500e-6, abs=40e-6)
    tv = np.array([1.8, 3.8])
    err = np.abs(truth.to_video(model.to_imu(tv)) - tv)
    assert err[0] < 1e-4 and err[1] < 5e-4, err


def test_band_samples_near_a_step_or_in_its_gap_are_left_out():
    steps = [ClockStep(60, 0.9, 1.0, 0.1), ClockStep(150, 2.4, 2.5, -0.05)]
    p = np.array([0.5, 0.99, 1.05, 1.11, 1.2, 2.49, 2.51, 2.6, 3.0])
    np.testing.assert_array_equal(segment_of(p, steps, 1 / 60), [0, -1, -1, -1, 1, -1, -1, 2, 2])


def test_a_short_clip_with_drift_and_a_step_end_to_end(synthetic_clip, monkeypatch):
    """4 s at 60 fps (160x90), -1000 ppm and a -220 ms step: every frame's sample within 0.2 ms of its own
    (RMS 0.10 ms); the window fit's offsets alone leave 0.33 ms (RMS 0.24)."""
    import fwstab.motion.clock_sync as clock_sync
    from fwstab.data.source import load_source
    from fwstab.stabilize.autosync import auto_sync
    from fwstab.synth.generate import ClipSpec, VideoConfig
    from motion.test_clock_sync import clock_faults, frame_errors

    short = VideoConfig(width=160, height=90, fps=60.0, duration_s=4.0)
    d = synthetic_clip(ClipSpec("architecture", 6, short, faults=clock_faults(1, 1000.0)))
    worst = {}
    for refine in (False, True):
        monkeypatch.setattr(clock_sync, "REFINE", refine)
        src = auto_sync(load_source(d), [], window_s=10.0, max_pairs=300)
        err = frame_errors(src, d)
        assert np.isfinite(err).all() and len(src.clip.meta.clock.steps) == 1
        worst[refine] = float(np.abs(err).max())
    assert worst[True] < 2e-4 < 2.5e-4 < worst[False], worst

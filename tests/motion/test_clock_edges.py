"""A clock step moved onto the gyro's own discontinuity (fwstab.motion.clock_edges)."""

from __future__ import annotations

import numpy as np
import pytest

from fwstab.imu.clock import ClockModel
from fwstab.imu.data import ImuData
from fwstab.motion.clock_edges import SHARP_RATIO, change_point, sharpen_steps
from fwstab.motion.clock_steps import ClockStep

RATE, TAU, SIZE = 500.0, 1.2345, 0.2


def motion(t: np.ndarray) -> np.ndarray:
    """A flapping flight's angular rate (rad/s): a 8.4 Hz wing beat with its harmonic, per axis."""
    f = 8.4
    return np.stack(
        [
            2.0 * np.sin(2 * np.pi * f * t) + 0.4 * np.sin(4 * np.pi * f * t + 0.3),
            0.6 * np.sin(2 * np.pi * f * t + 1.1),
            1.2 * np.sin(2 * np.pi * f * t + 2.0) + 0.2 * np.cos(6.0 * t),
        ],
        axis=1,
    )


def log(size: float = SIZE, noise: float = 0.005, seed: int = 0, vibration: float = 0.0) -> ImuData:
    """3 s at 500 Hz; the samples from ``TAU`` on measure the motion ``size`` s later (a joined log)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(3.0 * RATE)) / RATE
    w = motion(t + np.where(t >= TAU, size, 0.0)) + noise * rng.standard_normal((t.size, 3))
    if vibration:
        w += vibration * np.sin(2 * np.pi * 173.0 * t)[:, None] + 0.5 * vibration * rng.standard_normal((t.size, 3))
    return ImuData(t, w)


@pytest.mark.parametrize("size", [0.2, 0.03, -0.05])
@pytest.mark.parametrize("guess", [-0.0064, 0.009])
def test_the_change_point_is_found_within_a_sample_of_the_step(size, guess):
    got = change_point(log(size), TAU + guess, 1 / 60)
    assert got is not None
    t, ratio = got
    # the step lies between the samples either side of the boundary found: within one sample period
    assert abs(t - TAU) < 1.0 / RATE
    assert ratio > 10 * SHARP_RATIO


def test_smooth_motion_has_no_decisive_change_point():
    _, ratio = change_point(log(0.0), TAU, 1 / 60)
    assert ratio < SHARP_RATIO


def test_vibration_around_the_step_leaves_it_where_it_was():
    _, ratio = change_point(log(SIZE, vibration=1.5), TAU + 0.004, 1 / 60)
    assert ratio < SHARP_RATIO


def test_sharpen_moves_the_step_and_keeps_the_clock_model_consistent():
    imu = log()
    a, d, t_ref = -0.093, 1.3e-3, 0.5
    model = ClockModel((a, a + SIZE), d, (TAU - 0.0064,), t_ref)
    step = ClockStep(pair=131, t_imu=TAU - 0.0064, t_video=0.0, size=SIZE)
    moved, steps = sharpen_steps(imu, model, [step], 1 / 60)
    assert abs(moved.steps[0] - TAU) < 1.0 / RATE
    assert moved.offsets == model.offsets and moved.drift == d and moved.t_ref == t_ref
    assert steps[0].t_imu == moved.steps[0] and steps[0].size == SIZE and steps[0].pair == 131
    # the step's video time is where the segment before it puts its IMU time
    assert steps[0].t_video == pytest.approx(float(ClockModel((a,), d, (), t_ref).to_video(steps[0].t_imu)))
    # samples between the old and the new placement now keep the offset they measured with
    between = imu.t[(imu.t >= TAU - 0.0064) & (imu.t < TAU)]
    assert between.size == 3
    np.testing.assert_allclose(moved.offset(between) - model.offset(between), -SIZE)


def test_sharpen_leaves_a_step_without_a_decisive_change_point():
    imu = log(0.0)  # no discontinuity to find
    model = ClockModel((0.0, 0.05), 0.0, (TAU,), 0.0)
    step = ClockStep(pair=74, t_imu=TAU, t_video=TAU, size=0.05)
    assert sharpen_steps(imu, model, [step], 1 / 60) == (model, [step])


def test_a_step_at_the_log_edge_is_kept():
    imu = log()
    model = ClockModel((0.0, SIZE), 0.0, (0.004,), 0.0)
    step = ClockStep(pair=0, t_imu=0.004, t_video=0.004, size=SIZE)
    assert change_point(imu, 0.004, 0.002) is None
    assert sharpen_steps(imu, model, [step], 0.002) == (model, [step])

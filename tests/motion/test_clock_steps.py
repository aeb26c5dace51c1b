"""Where the whole-flight sync puts a step of the IMU clock (:func:`fwstab.motion.clock_search.locate_step`,
:func:`fwstab.motion.clock_steps.place_steps`) when the log has a dropout beside it, on constructed data: an IMU
logging a flapping flight's body rate (a 4 Hz wing beat over slower turns) through a known clock, samples
missing for ~150 ms around the step, and the flow's rotation of every frame pair (60 fps, global shutter)
seeing 0.6x of the rotation with noise."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from _shared import wingbeat_rate
from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul
from fwstab.imu.clock import ClockModel
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import integrate_gyro
from fwstab.motion.clock_fit import WindowFit
from fwstab.motion.clock_search import locate_step
from fwstab.motion.clock_steps import place_steps
from fwstab.motion.clock_sync import SyncWindow

FPS, RATE, BEAT = 60.0, 500.0, 0.25


def _rate(t: np.ndarray) -> np.ndarray:
    return wingbeat_rate(t, BEAT)


def _flight(truth: ClockModel, dropout: tuple[float, float], gain: float = 0.6, noise: float = 0.004, seed: int = 0):
    """The log (IMU clock, ``dropout``'s samples removed) and every frame pair of 4 s: ``(imu, t_start, rv)``."""
    ti = np.arange(-1.0, 6.0, 1.0 / RATE)
    ti = ti[(ti < dropout[0]) | (ti > dropout[1])]
    imu = ImuData(ti, _rate(truth.to_video(ti)))
    tv = np.arange(-0.5, 5.0, 2e-4)
    q = torch.as_tensor(integrate_gyro(tv, _rate(tv)))
    frames = np.arange(0.0, 4.0, 1.0 / FPS)
    ia = np.searchsorted(tv, frames - 1e-9)
    rv = quat_log(quat_mul(quat_conj(q[ia[:-1]]), q[ia[1:]])).numpy() * gain
    return imu, tv[ia], rv + np.random.default_rng(seed).normal(0.0, noise, rv.shape)


def _frame_error(model: ClockModel, truth: ClockModel, t: np.ndarray) -> np.ndarray:
    """The video time the IMU sample ``model`` puts at each of ``t`` measures, minus ``t`` (frames in a gap of
    the truth left out)."""
    err = truth.to_video(model.to_imu(t)) - t
    return err[np.isfinite(truth.to_imu(t))]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_overlap_step_beside_a_dropout_is_placed_where_the_log_measures_both(seed):
    """A -130 ms step (the log measures 2.64-2.77 s of video twice) inside a 154 ms dropout: every split
    between 2.64 and 2.77 s is right, and no pair tells apart those between 2.57 and 2.86 s (one offset or the
    other puts each in the dropout). Placed at the start of that run, 0.06 s early (frames 130 ms off), the
    step costs the run ~13 ms RMS; in its middle every frame is within 0.5 ms."""
    a, b = 0.011, 0.011 - 0.130
    truth = ClockModel((a, b), 0.0, (2.755,), 0.0)
    imu, t, rv = _flight(truth, (2.69, 2.844), seed=seed)
    got = locate_step(imu, t[:-1], t[1:], rv, a, b, 0.0, 0.0)
    assert got is not None
    T = got[1]
    assert 2.64 < T < 2.76, T
    tau = float(T - 0.011)
    err = _frame_error(ClockModel(truth.offsets, 0.0, (tau,), 0.0), truth, t)
    assert np.abs(err).max() < 5e-4, np.abs(err).max()


def test_a_step_beside_a_lone_window_is_confirmed_on_the_next_window_of_the_other_segment():
    """+150 ms at 1.75 s, inside the second of four 1 s windows, the log's next 160 ms missing: the first window
    is the only one of its offset, the second is the later segment's first inlier but measures it on no pair
    (the gap, then the dropout, reach past its end). Confirmed on those two windows alone the step gains 6 nats
    over the better offset alone (refused: ``JUMP`` is 20); with the third window it is kept, and every frame
    the log measures gets its own sample within 0.5 ms (the frames left without one lie within 0.1 s of the
    gap)."""
    a, b = -0.196, -0.196 + 0.150
    truth = ClockModel((a, b), 0.0, (1.946,), 0.0)
    imu, t, rv = _flight(truth, (1.947, 2.107))
    n = len(t)
    wins = [SyncWindow(s, min(s + 60, n), 0.0, 0.0, 0.0, 0.0, 1.0, 59) for s in range(0, n, 60)]
    fit = WindowFit(np.array([a, b]), 0.0, (1,), 0.0, np.array([0, 1, 1, 1]), np.zeros(4), np.ones(4), 0.0, False)

    def measure(lo, hi):
        pair = np.arange(lo, min(hi, n) - 1)
        return pair, rv[pair], np.zeros((len(pair), 2))

    got = place_steps(fit, wins, measure, imu, t, 0.0, 0.002, confirm=True)
    assert not isinstance(got, str), got
    offsets, steps = got
    assert len(steps) == 1 and steps[0].size == pytest.approx(0.150, abs=1e-9)
    model = ClockModel(tuple(offsets), 0.0, (steps[0].t_imu,), 0.0)
    mid = t[np.isfinite(truth.to_imu(t))]
    err = truth.to_video(model.to_imu(mid)) - mid
    measured = np.isfinite(err)
    assert np.abs(err[measured]).max() < 5e-4, np.abs(err[measured]).max()
    assert (np.abs(mid[~measured] - 1.9) < 0.1).all(), mid[~measured]

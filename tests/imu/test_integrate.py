"""Gyro integration and the OrientationTrack: known rotations recovered, second-order convergence, rolling-shutter
rows in closed form (SPEC 2: ``dq/dt = 0.5 q ⊗ (0, ω)``, body-frame ``ω``; row ``y`` of frame ``i`` is read at
``t_i + y / H * readout``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_angle_between, quat_exp, quat_mul, quat_slerp
from fwstab.geometry.rolling_shutter import mid_row_time, row_times
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import OrientationTrack, cumulative_quat_product, integrate_gyro


def angle_err(q_a: np.ndarray, q_b: np.ndarray) -> float:
    """Largest rotation angle (rad) between two stacks of quaternions."""
    return float(quat_angle_between(torch.as_tensor(q_a), torch.as_tensor(q_b)).max())


def qexp(r: np.ndarray) -> np.ndarray:
    return quat_exp(torch.as_tensor(np.asarray(r, dtype=np.float64))).numpy()


# ======================================================================== integration
RATES = [
    (2.0, 0.0, 0.0),
    (0.0, -3.0, 0.0),
    (0.0, 0.0, 0.5),
    (0.3, -0.7, 1.1),
    (10.0, 5.0, -2.0),  # fast: 11.4 rad/s
    (1e-7, 0.0, -2e-7),  # nearly still
]


@pytest.mark.parametrize("w", RATES)
def test_constant_rate_recovers_rotation(w):
    w = np.array(w)
    t = np.linspace(0.0, 2.0, 1001)  # 500 Hz
    q = integrate_gyro(t, np.tile(w, (t.size, 1)))
    assert q.shape == (1001, 4) and q.dtype == np.float64
    ref = qexp(w[None] * (t - t[0])[:, None])
    assert angle_err(q, ref) < 1e-6
    assert angle_err(q, ref) < 1e-11  # in fact exact to rounding
    assert np.abs(np.linalg.norm(q, axis=1) - 1).max() < 1e-14


def test_constant_rate_with_start_orientation_and_offset_start():
    w = np.array([0.4, -0.2, 0.9])
    t = 5.0 + np.arange(0, 1000) / 400.0
    q0 = qexp([0.3, 1.0, -0.5])
    q = integrate_gyro(t, np.tile(w, (t.size, 1)), q0)
    assert np.abs(q[0] - q0).max() < 1e-15
    # body-frame rate: q(t) = q0 ⊗ exp(ω (t - t0)), not exp(ω t) ⊗ q0
    ref = quat_mul(torch.as_tensor(q0), torch.as_tensor(qexp(w[None] * (t - 5.0)[:, None]))).numpy()
    assert angle_err(q, ref) < 1e-11
    wrong = quat_mul(torch.as_tensor(qexp(w[None] * (t - 5.0)[:, None])), torch.as_tensor(q0)).numpy()
    assert angle_err(q, wrong) > 0.1


@pytest.mark.parametrize(
    ("axis", "a", "b"), [((1, 0, 0), 0.5, 2.0), ((0.6, -0.8, 0.0), -1.0, 3.0), ((1, 2, 2), 2.0, -1.5)]
)
def test_linear_rate_about_fixed_axis(axis, a, b):
    """Rate ``(a + b t) n``: angle ``a t + b t^2 / 2`` about ``n`` (the trapezoid step is exact for it)."""
    n = np.array(axis, dtype=float) / np.linalg.norm(axis)
    t = np.arange(0, 1501) / 500.0  # 3 s at 500 Hz
    gyro = (a + b * t)[:, None] * n
    q = integrate_gyro(t, gyro)
    ref = qexp(n * (a * t + b * t**2 / 2)[:, None])
    assert angle_err(q, ref) < 1e-6
    assert angle_err(q, ref) < 1e-10


def test_irregular_sample_spacing():
    rng = np.random.default_rng(2)
    t = 0.25 + np.cumsum(rng.uniform(0.0005, 0.006, 800))  # jittery 180-2000 Hz, ~2.6 s
    w = np.array([1.3, -0.4, 2.2])
    q = integrate_gyro(t, np.tile(w, (t.size, 1)))
    assert angle_err(q, qexp(w[None] * (t - t[0])[:, None])) < 1e-6
    n = np.array([0.0, 0.6, 0.8])
    a, b = 0.7, -1.1
    tt = t - t[0]
    q = integrate_gyro(t, (a + b * tt)[:, None] * n)
    assert angle_err(q, qexp(n * (a * tt + b * tt**2 / 2)[:, None])) < 1e-6


def test_sinusoidal_rate_converges_second_order():
    """ω = A sin(2π f t) n: angle = A / (2π f) (1 - cos 2π f t); the error of the mean-rate step falls 4x when
    the sample spacing halves (second order, as documented)."""
    n = np.array([1.0, 0.0, 0.0])
    A, f = 2.0, 5.0
    errs = []
    for rate in (500.0, 1000.0, 2000.0):
        t = np.arange(0, int(rate) + 1) / rate
        q = integrate_gyro(t, (A * np.sin(2 * np.pi * f * t))[:, None] * n)
        ref = qexp(n * (A / (2 * np.pi * f) * (1 - np.cos(2 * np.pi * f * t)))[:, None])
        errs.append(angle_err(q, ref))
    assert errs[0] < 1e-4
    assert 3.5 < errs[0] / errs[1] < 4.5 and 3.5 < errs[1] / errs[2] < 4.5


def test_non_commuting_rates_match_sequential_product():
    """A rate whose axis changes (rotations do not commute): the parallel scan equals the step-by-step
    product q_{k+1} = q_k ⊗ exp((ω_k + ω_{k+1}) / 2 dt)."""
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.001, 0.004, 300))
    gyro = rng.normal(0, 4, (300, 3))
    q = integrate_gyro(t, gyro)
    ref = [np.array([1.0, 0, 0, 0])]
    for k in range(299):
        step = qexp(0.5 * (gyro[k] + gyro[k + 1]) * (t[k + 1] - t[k]))
        ref.append(quat_mul(torch.as_tensor(ref[-1]), torch.as_tensor(step)).numpy())
    assert angle_err(q, np.stack(ref)) < 1e-12


@pytest.mark.parametrize("n", [1, 2, 3, 37, 64, 65])
def test_cumulative_quat_product(n):
    rng = np.random.default_rng(n)
    dq = quat_exp(torch.as_tensor(rng.normal(0, 1, (n, 3))))
    out = cumulative_quat_product(dq)
    acc = dq[0]
    assert torch.allclose(out[0], acc, atol=1e-15)
    for i in range(1, n):
        acc = quat_mul(acc, dq[i])
        assert (out[i] - acc).abs().max() < 1e-13


def test_integrate_single_sample():
    q = integrate_gyro(np.array([3.0]), np.array([[1.0, 2.0, 3.0]]))
    assert q.tolist() == [[1.0, 0.0, 0.0, 0.0]]


# ================================================================== OrientationTrack, rows
def constant_track(w, t0=0.0, t1=2.0, rate=200.0, offset=0.0) -> OrientationTrack:
    t = t0 + np.arange(0, round((t1 - t0) * rate) + 1) / rate
    imu = ImuData(t, np.tile(np.asarray(w, float), (t.size, 1)))
    return OrientationTrack.from_imu(imu, offset)


def test_track_at_slerps_between_samples():
    w = np.array([0.5, -1.0, 2.0])
    track = constant_track(w, rate=50.0)
    # any time, not only sample times: slerp of a constant-rate track is exact
    times = np.random.default_rng(4).uniform(0, 2, 300)
    assert angle_err(track.at(times), qexp(w[None] * times[:, None])) < 1e-12
    # at sample times: the samples themselves (up to sign)
    assert angle_err(track.at(track.t), track.q) < 1e-14
    # explicitly: the midpoint of two samples is their slerp midpoint
    mid = track.at(0.5 * (track.t[10] + track.t[11]))
    ref = quat_slerp(torch.as_tensor(track.q[10]), torch.as_tensor(track.q[11]), 0.5).numpy()
    assert angle_err(mid, ref) < 1e-14
    assert track.at(1.0).shape == (4,)
    assert track.at(np.zeros((2, 5))).shape == (2, 5, 4)
    assert (track.at(times)[:, 0] >= 0).all()


def test_track_at_raises_outside_and_extrapolate_holds():
    track = constant_track([0.0, 1.0, 0.0], t0=1.0, t1=3.0, offset=0.5)  # video clock [1.5, 3.5]
    assert track.t_range == (1.5, 3.5)
    for bad in (1.49, 3.51, np.array([2.0, 4.0]), np.array([[0.0]])):
        with pytest.raises(InputError, match=r"track covers \[1\.5000, 3\.5000\] s"):
            track.at(bad)
    track.at(np.array([1.5, 3.5]))  # the ends themselves are inside
    held = track.at(np.array([0.0, 10.0]), extrapolate=True)
    assert angle_err(held[0], track.q[0]) < 1e-14 and angle_err(held[1], track.q[-1]) < 1e-14


def test_track_time_offset_moves_imu_clock_to_video_clock():
    w = np.array([0.0, 0.0, 1.0])
    track = constant_track(w, t0=0.0, t1=1.0, offset=0.25)  # t_video = t_imu + 0.25
    assert track.t[0] == 0.25 and track.t[-1] == 1.25
    assert angle_err(track.at(0.75), qexp(w * 0.5)) < 1e-13


def test_row_times_numbers():
    assert np.allclose(row_times(1.0, 4, 0.01), [1.0, 1.0025, 1.005, 1.0075], atol=0, rtol=1e-15)
    rt = row_times(np.array([0.0, 1 / 60]), 1080, 0.01001, rows=np.array([0, 540, 1079]))
    assert rt.shape == (2, 3) and rt.dtype == np.float64
    assert np.allclose(rt[1], 1 / 60 + np.array([0, 540, 1079]) / 1080 * 0.01001, atol=1e-16)
    assert np.array_equal(row_times(np.array([2.0, 3.0]), 3, 0.0), [[2.0, 2.0, 2.0], [3.0, 3.0, 3.0]])
    assert row_times(np.zeros((2, 3)), 5, 0.01).shape == (2, 3, 5)
    assert mid_row_time(1.0, 1080, 0.01) == pytest.approx(1.0 + 539.5 / 1080 * 0.01, abs=1e-15)
    assert np.allclose(mid_row_time(np.array([0.0, 1.0]), 4, 0.008), [0.003, 1.003], atol=1e-15)


@pytest.mark.parametrize(("readout", "offset"), [(0.01001, 0.0), (0.03, 0.137), (0.0, -0.05)])
def test_rolling_shutter_rows_closed_form(readout, offset):
    """Constant rate ω, readout r, IMU starting at t0 (video clock): row y of the frame starting at t_i has
    q = exp(ω (t_i + y / H r - t0))."""
    w = np.array([1.5, -0.7, 0.4])
    H = 90
    fps = 60.0
    track = constant_track(w, t0=-0.2, t1=1.0, rate=500.0, offset=offset)
    t0 = -0.2 + offset
    t_start = 0.1 + np.arange(8) / fps
    q = track.per_frame_rows(t_start, H, readout)
    assert q.shape == (8, H, 4)
    y = np.arange(H)
    t_row = t_start[:, None] + y[None] / H * readout
    ref = qexp(w * (t_row - t0)[..., None])
    assert angle_err(q.reshape(-1, 4), ref.reshape(-1, 4)) < 1e-9
    # rows subset
    sub = track.per_frame_rows(t_start, H, readout, rows=np.array([0, 45, 89]))
    assert angle_err(sub.reshape(-1, 4), q[:, [0, 45, 89]].reshape(-1, 4)) < 1e-14
    # the spread within one frame is |ω| (H - 1) / H r
    spread = angle_err(q[3, -1], q[3, 0])
    assert spread == pytest.approx(np.linalg.norm(w) * (H - 1) / H * readout, abs=1e-12)


def test_angular_velocity_and_relative_to():
    w = np.array([0.2, 0.3, -0.6])
    track = constant_track(w, rate=100.0)
    assert np.abs(track.angular_velocity() - w).max() < 1e-12
    other = constant_track([0.0, 0.0, 0.0], rate=100.0)
    rel = track.relative_to(other)
    assert angle_err(rel, track.q) < 1e-14


def test_coverage_tolerance_and_padding():
    from fwstab.errors import InputError
    from fwstab.imu.data import ImuData

    t = np.arange(0.004, 1.0, 0.002)
    imu = ImuData(t, np.tile([0.1, 0.0, 0.0], (len(t), 1)))
    imu.check_covers(0.0, 1.0)  # 4 ms short at the start: two periods allowed
    with pytest.raises(InputError, match="covers"):
        imu.check_covers(-0.01, 1.0)
    p = imu.padded_to(0.0, 1.0)
    assert p.t[0] == 0.0 and p.t[-1] == 1.0 and len(p) == len(imu) + 2
    np.testing.assert_array_equal(p.gyro[0], imu.gyro[0])

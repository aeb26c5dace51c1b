"""The whole-flight sync's pieces on constructed data: the window fit (constant / drift / drift + 2 steps / an
outlier window / an aliased window), a step placed at its frame pair among exact flow rotations, a segment
between two close steps (and none from an alias of a step's gap), an offset at one end of an interval (also
one found on the pairs after a step, before a quiet end)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul
from fwstab.imu.clock import ClockModel
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import integrate_gyro
from fwstab.motion.clock_fit import fit_windows, sigma_floor, step_interval
from fwstab.motion.clock_search import edge_level, edge_offset, locate_step, middle_level, refine_step, step_gain

T = np.arange(8) * 8.0 + 1.0  # 8 windows over a minute of video
SIG = np.full(8, 1e-4)  # each measured to 0.1 ms


def _fit(offsets, noise=0.0, seed=0, **kw):
    o = np.asarray(offsets, float) + np.random.default_rng(seed).normal(0.0, noise, len(T))
    return fit_windows(T, o, sigma_floor(SIG), **kw)


def test_a_constant_stays_constant_and_noise_makes_no_drift_or_step():
    for seed in range(40):
        f = _fit(np.full(8, 0.050), noise=1e-4, seed=seed)
        assert f.kind == "constant" and f.weight.sum() == 8, (seed, f.kind)
        assert abs(f.offsets[0] - 0.050) < 1e-4
    # windows that scatter 3x their error do not grow steps either
    assert all(_fit(np.full(8, 0.05), noise=3e-4, seed=s).breaks == () for s in range(40))


def test_a_drift_is_a_line():
    u = T - 0.05
    for seed in range(20):
        f = _fit(0.050 + 500e-6 * u, noise=1e-4, seed=seed)
        assert f.kind == "drift" and f.drift == pytest.approx(500e-6, abs=1e-5)
        assert np.abs(f.residual).max() < 4e-4
    assert _fit(0.05 + 20e-6 * u).kind == "drift"  # 1.1 ms over the minute is still found
    assert _fit(0.05 + 2e-6 * u).kind == "constant"  # 0.1 ms is not worth a parameter


def test_drift_and_two_steps():
    off = 0.020 + 520e-6 * T + np.where(T > 20, 0.1203, 0.0) + np.where(T > 45, -0.0410, 0.0)
    f = _fit(off, noise=1e-4, seed=3)
    assert f.kind == "drift + 2 steps" and f.breaks == (3, 6)
    assert f.drift == pytest.approx(520e-6, abs=2e-5)
    np.testing.assert_allclose(np.diff(f.offsets), [0.1203, -0.0410], atol=5e-4)
    assert step_interval(f, 0) == (2, 3) and step_interval(f, 1) == (5, 6)
    assert f.segment.tolist() == [0, 0, 0, 1, 1, 1, 2, 2]


def test_an_outlier_window_is_an_outlier_not_a_step():
    off = np.full(8, 0.050)
    off[4] += 0.080
    f = _fit(off, noise=1e-4, seed=1)
    assert f.kind == "constant" and f.weight.tolist() == [1, 1, 1, 1, 0, 1, 1, 1]
    assert f.residual[4] == pytest.approx(0.080, abs=3e-4)
    # one window alone after a step is an outlier too: a segment needs two
    off = np.full(8, 0.050)
    off[7] -= 0.2
    assert _fit(off).kind == "constant" and _fit(off).weight[7] == 0
    off[6] -= 0.2
    assert _fit(off).breaks == (6,)


def test_an_aliased_window_takes_its_second_minimum():
    """A periodic motion made window 3's deepest cost minimum one period (92 ms) off; its second minimum
    is the clock's, and the fit chooses it (paying its prior) over calling the window an outlier."""
    u = T - 0.05
    truth = 0.050 + 500e-6 * u
    O = np.stack([truth, np.full(8, np.nan)], axis=1)
    O[3] = [truth[3] - 0.092, truth[3]]
    P = np.zeros((8, 2))
    P[3, 1] = 6.0
    f = fit_windows(T, O, sigma_floor(SIG), P)
    assert f.kind == "drift" and f.weight.sum() == 8 and f.candidate.tolist() == [0, 0, 0, 1, 0, 0, 0, 0]
    assert f.offset[3] == truth[3] and np.abs(f.residual).max() < 1e-9


# --------------------------------------------------------------------------------------- step placement
FPS, RATE = 30.0, 500.0


def _rate(t: np.ndarray) -> np.ndarray:
    """A smooth, non-periodic body rate (rad/s) on the video clock."""
    return np.stack(
        [
            0.6 * np.sin(2.1 * t) + 0.3 * np.sin(5.3 * t + 1),
            0.5 * np.cos(3.7 * t),
            0.4 * np.sin(1.3 * t + 2 * np.sin(0.7 * t)),
        ],
        -1,
    )


def _scene(model: ClockModel):
    """An IMU logging ``_rate`` through the clock ``model``, and exact flow rotations of every frame pair."""
    ti = np.arange(-1.0, 12.0, 1.0 / RATE)
    imu = ImuData(ti, _rate(model.to_video(ti)))
    tv = np.arange(-0.5, 11.0, 1e-3)  # the true orientation, integrated finely on the video clock
    q = torch.as_tensor(integrate_gyro(tv, _rate(tv)))
    frames = np.arange(0.0, 10.0, 1.0 / FPS)
    s_a, s_b = frames[:-1] + 0.004, frames[1:] + 0.004  # the rows the rotations rest on
    ia, ib = np.searchsorted(tv, s_a - 1e-9), np.searchsorted(tv, s_b - 1e-9)
    rv = quat_log(quat_mul(quat_conj(q[ia]), q[ib])).numpy()
    return imu, s_a, tv[ia], tv[ib], rv


@pytest.mark.parametrize("size", [0.06, -0.06])
def test_a_step_is_placed_at_its_frame_pair_then_finely(size):
    model = ClockModel((0.03, 0.03 + size), 400e-6, (5.0,), 0.0)
    imu, _, s_a, s_b, rv = _scene(model)
    got = locate_step(imu, s_a, s_b, rv, 0.03, 0.03 + size, 400e-6, 0.0)
    assert got is not None
    k, T0 = got
    end = model.step_t_video()[0]  # the last video time the earlier segment measures
    if size > 0:  # the gap's start: the pair that holds it
        assert s_a[k] - 1 / FPS <= end <= s_b[k] + 1 / FPS
    else:  # anywhere in the stretch measured twice (the earlier one is kept)
        assert end - abs(size) - 1 / FPS <= T0 <= end + 1 / FPS
    T = refine_step(imu, s_a, s_b, rv, 0.03, 0.03 + size, 400e-6, 0.0, T0, 1 / FPS)
    if size > 0:
        assert T == pytest.approx(end, abs=2e-3)
    found = ClockModel((0.03, 0.03 + size), 400e-6, ((T - 0.03) / (1 + 400e-6),), 0.0)
    tv = np.arange(0.1, 9.9, 1e-3)
    ti = found.to_imu(tv)
    ok = np.isfinite(ti)
    assert (~ok).sum() == pytest.approx(max(size, 0) * 1e3, abs=1)  # only the gap lacks samples
    err = model.to_video(ti[ok]) - tv[ok]
    assert (np.abs(err) > 1e-6).sum() <= 2  # every video time but those the ms grid splits gets its own sample


def test_two_steps_closer_than_the_windows_make_a_middle_segment():
    model = ClockModel((0.03, 0.13, 0.08), 0.0, (4.0, 4.6), 0.0)
    imu, _, s_a, s_b, rv = _scene(model)
    got = middle_level(imu, s_a, s_b, rv, 0.03, 0.08, 0.0, 0.0, 0.002)
    assert got is not None
    c, j1, j2 = got
    assert c == pytest.approx(0.13, abs=0.0021)
    assert s_b[j1] == pytest.approx(4.03, abs=2 / FPS) and s_a[j2] == pytest.approx(4.73, abs=0.2)
    one = ClockModel((0.03, 0.08), 0.0, (4.3,), 0.0)
    imu1, _, s_a1, s_b1, rv1 = _scene(one)
    assert middle_level(imu1, s_a1, s_b1, rv1, 0.03, 0.08, 0.0, 0.0, 0.002) is None


def _periodic_scene(model: ClockModel, period: float, noise: float):
    """A flapping flight (body rate periodic with ``period`` s, a slow drift on top) through the clock ``model``:
    the IMU and the flow rotations of 2 s of 60 fps video from 1 s, each axis with ``noise`` rad of flow
    error."""

    def rate(t):
        w = 2 * np.pi / period
        slow = np.stack([0.1 * np.sin(1.3 * t), 0.1 * np.cos(0.7 * t), 0.05 * np.sin(0.9 * t)], -1)
        return slow + np.stack([1.5 * np.sin(w * t), np.cos(w * t), 0.3 * np.sin(w * t + 1)], -1)

    ti = np.arange(-1.0, 7.0, 1.0 / RATE)
    imu = ImuData(ti, rate(model.to_video(ti)))
    tv = np.arange(-0.5, 6.0, 1e-3)
    q = torch.as_tensor(integrate_gyro(tv, rate(tv)))
    frames = np.arange(1.0, 3.0, 1 / 60.0)
    ia, ib = np.searchsorted(tv, frames[:-1] + 0.004 - 1e-9), np.searchsorted(tv, frames[1:] + 0.004 - 1e-9)
    rv = quat_log(quat_mul(quat_conj(q[ia]), q[ib])).numpy()
    return imu, tv[ia], tv[ib], rv + np.random.default_rng(0).normal(0.0, noise, rv.shape)


def test_an_offset_that_only_matches_a_steps_gap_is_no_middle_segment():
    """A step of +70 ms leaves 4 frame pairs that no sample measures; on a flapping flight an offset a few wing
    beats off explains them by chance, which must not make two steps (it did while the gap cost the one step
    as much as an unexplained pair); two real steps 0.5 s apart still make their segment."""
    one = ClockModel((0.01, 0.08), 0.0, (2.0,), 0.0)
    imu, s_a, s_b, rv = _periodic_scene(one, 0.25, 1e-3)
    assert middle_level(imu, s_a, s_b, rv, 0.01, 0.08, 0.0, 0.0, 0.002) is None
    two = ClockModel((0.01, 0.11, 0.06), 0.0, (1.8, 2.3), 0.0)
    imu, s_a, s_b, rv = _periodic_scene(two, 0.25, 1e-3)
    c, j1, j2 = middle_level(imu, s_a, s_b, rv, 0.01, 0.06, 0.0, 0.0, 0.002)
    assert c == pytest.approx(0.11, abs=0.0021)
    assert s_b[j1] == pytest.approx(1.81, abs=2 / 60) and s_a[j2] == pytest.approx(2.41, abs=0.1)


def test_an_offset_at_the_start_of_an_interval_is_found_inside_a_window():
    """Frames 1.0-2.0 s around a step of -150 ms at 1.6 s video (the window holding it is neither offset; video
    1.45-1.6 s is measured twice, a split anywhere there is right) and a known window 2.0-3.0 s on the later
    offset: the earlier offset and where it ends, from either end; without a step nothing, and the step beats
    either offset alone by far."""
    taus = np.arange(-1.0, 1.0005, 0.002)
    model = ClockModel((0.03, -0.12), 0.0, (1.6 - 0.03,), 0.0)
    imu, s_a, s_b, rv = _periodic_scene(model, 0.25, 1e-3)
    known = int((s_a >= 2.0).sum())
    c, n = edge_level(imu, s_a, s_b, rv, -0.12, 0.0, 0.0, taus, True, known)
    assert c == pytest.approx(0.03, abs=0.0021)
    assert 1.45 - 1 / 60 <= 0.5 * (s_a[n] + s_b[n]) <= 1.6 + 1 / 60  # in the stretch of video measured twice
    assert step_gain(imu, s_a, s_b, rv, 0.03, -0.12, 0.0, 0.0) > 100
    # the same at the end: the later offset over the last pairs
    c, n = edge_level(imu, s_a, s_b, rv, 0.03, 0.0, 0.0, taus, False, int((s_b <= 1.5).sum()))
    assert c == pytest.approx(-0.12, abs=0.0021) and 1.45 - 1 / 60 <= 0.5 * (s_a[-n - 1] + s_b[-n - 1]) <= 1.6 + 1 / 60
    flat = ClockModel((-0.12,), 0.0, (), 0.0)
    imu, s_a, s_b, rv = _periodic_scene(flat, 0.25, 1e-3)
    assert edge_level(imu, s_a, s_b, rv, -0.12, 0.0, 0.0, taus, True, known) is None
    assert step_gain(imu, s_a, s_b, rv, 0.03, -0.12, 0.0, 0.0) < 5


def test_a_dropout_in_the_log_is_no_offset_of_its_own(monkeypatch):
    """120 ms of the log missing (video 1.30-1.42 s) on a constant clock: the pairs there see the held
    interpolation at every offset that puts them across the hole, so they weigh for none (without that an
    offset that moves them off the hole is taken for a step)."""
    import fwstab.motion.clock_search as clock_search

    taus = np.arange(-1.0, 1.0005, 0.002)
    flat = ClockModel((-0.12,), 0.0, (), 0.0)
    imu, s_a, s_b, rv = _periodic_scene(flat, 0.25, 1e-3)
    keep = (imu.t < 1.30 + 0.12) | (imu.t > 1.42 + 0.12)
    holed = ImuData(imu.t[keep], imu.gyro[keep])
    known = int((s_a >= 2.0).sum())
    assert clock_search.in_log_gap(holed, s_a + 0.12, s_b + 0.12).sum() == 8
    assert edge_level(holed, s_a, s_b, rv, -0.12, 0.0, 0.0, taus, True, known) is None
    monkeypatch.setattr(clock_search, "in_log_gap", lambda imu, t_a, t_b: np.zeros(np.shape(t_a), bool))
    assert edge_level(holed, s_a, s_b, rv, -0.12, 0.0, 0.0, taus, True, known) is not None


def _quiet_end_scene(model: ClockModel, noise: float, quiet_from: float = 2.45):
    """2 s of 60 fps video from 1 s through the clock ``model``: a body rate of incommensurate sines, 0.4x of it
    from video ``quiet_from`` on, where the flow errs by ``noise`` rad per axis (1 mrad before)."""
    f = np.array([[1.3, 2.1, 3.7], [1.9, 2.9, 4.3], [0.7, 3.1, 5.3]])
    phase = np.random.default_rng(0).uniform(0.0, 2 * np.pi, f.shape)

    def rate(t):
        w = np.sin(2 * np.pi * f * t[..., None, None] + phase).sum(-1) * np.array([0.6, 0.5, 0.3])
        return w * np.where(t > quiet_from, 0.4, 1.0)[..., None]

    ti = np.arange(-1.0, 7.0, 1.0 / RATE)
    imu = ImuData(ti, rate(model.to_video(ti)))
    tv = np.arange(-0.5, 6.0, 1e-3)
    q = torch.as_tensor(integrate_gyro(tv, rate(tv)))
    frames = np.arange(1.0, 3.0, 1 / 60.0)
    ia, ib = np.searchsorted(tv, frames[:-1] + 0.004 - 1e-9), np.searchsorted(tv, frames[1:] + 0.004 - 1e-9)
    rv = quat_log(quat_mul(quat_conj(q[ia]), q[ib])).numpy()
    sd = np.where((tv[ia] > quiet_from)[:, None], noise, 1e-3)
    return imu, tv[ia], tv[ib], rv + np.random.default_rng(1).normal(0.0, 1.0, rv.shape) * sd


def test_an_offset_at_the_end_found_on_the_pairs_after_the_step_when_the_end_is_quiet():
    """A +74 ms step at video 2.3 s, 0.15 s of strong motion after it, then a quiet end whose flow errs 5 mrad:
    every pair after the step costs more than edge_level's cap at any offset, so its split gains nothing;
    the offset estimated on the pairs after a change point makes the step, near its frame pair; without a step
    neither finds one."""
    taus = np.arange(-1.0, 1.0005, 0.002)
    step = ClockModel((0.01, 0.084), 0.0, (2.3 - 0.01,), 0.0)
    imu, s_a, s_b, rv = _quiet_end_scene(step, 0.005)
    known = int((s_b <= 1.5).sum())
    assert edge_level(imu, s_a, s_b, rv, 0.01, 0.0, 0.0, taus, False, known) is None
    c, n = edge_offset(imu, s_a, s_b, rv, 0.01, 0.0, 0.0, (-1.0, 1.0), False, known)
    assert c == pytest.approx(0.084, abs=0.006)
    assert 0.5 * (s_a[-n - 1] + s_b[-n - 1]) == pytest.approx(2.3, abs=1.5 / 60)
    assert step_gain(imu, s_a, s_b, rv, 0.01, c, 0.0, 0.0) > 30
    flat = ClockModel((0.01,), 0.0, (), 0.0)
    imu, s_a, s_b, rv = _quiet_end_scene(flat, 0.005)
    assert edge_level(imu, s_a, s_b, rv, 0.01, 0.0, 0.0, taus, False, known) is None
    assert edge_offset(imu, s_a, s_b, rv, 0.01, 0.0, 0.0, (-1.0, 1.0), False, known) is None

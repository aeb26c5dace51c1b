"""The offset's accuracy on constructed data: a flow that sees only part of the rotation (the gain fit), and a
rolling-shutter frame pair's rotation fitted per band of rows (each at its own read-out time)."""

from __future__ import annotations

import numpy as np
import pytest

from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO
from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import OrientationTrack
from fwstab.motion.clock_steps import pair_times
from fwstab.motion.clock_sync import FINAL_BANDS, band_samples
from fwstab.motion.rotation import flow_band_rotations, rotation_from_flow
from fwstab.motion.rotational_flow import rotational_flow
from fwstab.motion.sync import estimate_offset, fitted_gain


def _ramped_gyro() -> ImuData:
    """6 s at 500 Hz: jitter whose amplitude grows over the flight (so ``|g(τ)|²`` is not flat in ``τ``)."""
    t = np.arange(0.0, 6.0, 1 / 500)
    ramp = 0.2 + t / 6
    w = np.stack(
        [ramp * np.sin(2 * np.pi * 7 * t), 0.6 * ramp * np.sin(2 * np.pi * 5 * t + 1), 0.3 * np.sin(6 * np.pi * t + 2)],
        -1,
    )
    return ImuData(t=t, gyro=w)


def test_the_gain_fit_makes_the_offset_blind_to_a_flow_seeing_a_third_of_the_rotation():
    imu, tau0 = _ramped_gyro(), 0.0371
    frames = np.arange(1.0, 5.0, 1 / 30)
    s_a, s_b = frames[:-1], frames[1:]
    track = OrientationTrack.from_imu(imu)
    rel = quat_log(quat_mul(quat_conj(track.at(s_a - tau0)), track.at(s_b - tau0)))
    # the full rotation: both find the offset
    for gain in (False, True):
        assert abs(estimate_offset(imu, s_a, s_b, rel, gain=gain).offset - tau0) < 5e-6
    # 0.3 of it (a flow on heavily compressed video): the plain cost's minimum moves by ~0.18 ms, the gain's not
    plain = estimate_offset(imu, s_a, s_b, 0.3 * rel).offset - tau0
    fitted = estimate_offset(imu, s_a, s_b, 0.3 * rel, gain=True)
    assert abs(plain) > 1e-4, plain
    assert abs(fitted.offset - tau0) < 5e-6
    assert fitted.confidence > 0.8


def test_fitted_gain_is_per_axis_and_never_negative():
    g = np.array([[1.0, 2.0, 1.0], [2.0, -1.0, -1.0]])
    r = np.array([[0.5, -2.0, 0.3], [1.0, 1.0, -0.3]])
    a = fitted_gain(g, r) / g
    assert a[0] == pytest.approx([0.5, 0.0, 0.3])  # axis 1 anti-correlated: gain 0, not -1
    assert np.allclose(a[0], a[1])


def test_band_rotations_at_their_rows_time_recover_the_offset_a_whole_frame_fit_misses():
    """Exact rolling-shutter flow (160x90 fisheye, 60 fps, readout 10 ms) of a jittering camera (8-30 Hz):
    the one rotation fitted to a pair's whole frame blends rows read 10 ms apart and puts the offset ~0.12 ms
    off; its two bands' rotations, each at its own rows' time, recover it within 0.03 ms."""
    cam = WALKSNAIL_AVATAR_PRO.scaled(160, 90)
    fps, readout, tau0 = 60.0, 0.01001, 0.0213
    rng = np.random.default_rng(1)
    t = np.arange(-0.5, 3.5, 1 / 500)
    f, ph, amp = rng.uniform(8, 30, 3), rng.uniform(0, 6.3, 3), rng.uniform(0.3, 0.8, 3)
    imu = ImuData(t=t, gyro=amp * np.sin(2 * np.pi * f * t[:, None] + ph) + 0.2 * np.sin(np.pi * t[:, None]))
    track = OrientationTrack.from_imu(imu)
    t_start = np.arange(0.0, 2.0, 1 / fps)
    H = cam.height
    row_t = t_start[:, None] + np.arange(H) / H * readout  # video time of every row (SPEC 2)
    q = track.at((row_t - tau0).reshape(-1)).reshape(len(t_start), H, 4)  # t_video = t_imu + tau0
    flows = rotational_flow(cam, q[:-1], q[1:])
    pair = np.arange(len(flows))
    fits = [rotation_from_flow(cam, fl, bands=FINAL_BANDS) for fl in flows]
    rv = np.array([w.rotvec for w in fits])
    rows = np.array([(w.row_a / H, w.row_b / H) for w in fits])
    err_whole = estimate_offset(imu, *pair_times(t_start, readout, pair, rows), rv).offset - tau0
    b_rv, b_rows = np.array([b.band_rotvec for b in fits]), np.array([b.band_rows for b in fits])
    s_a, s_b, r = band_samples(t_start, readout, pair, b_rv, b_rows)
    assert s_a.shape == (FINAL_BANDS * len(flows),) and r.shape == (FINAL_BANDS * len(flows), 3)
    err_bands = estimate_offset(imu, s_a, s_b, r, gain=True).offset - tau0
    assert abs(err_whole) > 8e-5, err_whole
    assert abs(err_bands) < 3e-5, err_bands


def test_flow_band_rotations_add_the_bands_to_the_whole_frame_fit():
    cam = WALKSNAIL_AVATAR_PRO.scaled(160, 90)
    rng = np.random.default_rng(3)
    frames = [np.clip(rng.normal(128, 40, (90, 160)), 0, 255).astype(np.uint8)]
    frames.append(np.roll(frames[0], 2, axis=1))

    class Shift:  # a flow of 2 px to the right everywhere
        def compute(self, a, b):
            return np.stack([np.full(a.shape, 2.0, np.float32), np.zeros(a.shape, np.float32)])

    rv, rows, b_rv, b_rows = flow_band_rotations(frames, Shift(), cam, 2)
    assert rv.shape == (1, 3) and b_rv.shape == (1, 2, 3) and b_rows.shape == (1, 2, 2)
    whole = rotation_from_flow(cam, Shift().compute(frames[0], frames[1]))  # the pair's rotation is unchanged
    assert np.array_equal(rv[0], whole.rotvec) and rows[0] == pytest.approx([whole.row_a / 90, whole.row_b / 90])
    assert b_rows[0, 0, 0] < 0.5 < b_rows[0, 1, 0]  # the top band's rows above the bottom one's
    assert b_rv[0, :, 1] == pytest.approx([rv[0, 1]] * 2, abs=1e-3)  # a pan of 2 px: each band sees it

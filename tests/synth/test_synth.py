"""Synthetic data generator: determinism, IMU vs ground truth, rolling shutter, renderer convention."""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest
import torch

from fwstab.data import Clip
from fwstab.errors import InputError
from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO, PinholeCamera
from fwstab.geometry.quaternion import quat_angle_between, quat_conj, quat_mul
from fwstab.geometry.rolling_shutter import row_times
from fwstab.imu.integrate import integrate_gyro
from fwstab.synth.flight import CATEGORIES, FlightConfig, FlightModel
from fwstab.synth.foreground import ForegroundConfig
from fwstab.synth.generate import ClipSpec, VideoConfig, generate_clip, plan_dataset
from fwstab.synth.imu import ImuSynthConfig
from fwstab.synth.scene import procedural_scene

TINY = VideoConfig(width=160, height=90, fps=30.0, duration_s=1.0)


def _angle(a, b) -> np.ndarray:
    return quat_angle_between(torch.as_tensor(a), torch.as_tensor(b)).numpy()


@pytest.fixture(scope="module")
def clip(synthetic_clip) -> Clip:
    return Clip.load(synthetic_clip(ClipSpec("roll", 7, TINY, foreground=ForegroundConfig(count=1))))


def test_clip_layout_and_meta(clip: Clip):
    assert clip.n_frames == 30
    info = clip.video_info()
    assert (info.width, info.height) == (160, 90)
    assert abs(float(info.fps) - 30.0) < 1e-6
    assert clip.meta.readout == pytest.approx(0.01001)
    assert clip.meta.time_offset == 0.0  # unknown to methods
    assert clip.camera.kind == "fisheye" and clip.camera.fx == pytest.approx(940 / 12)
    gt = clip.gt()
    assert -0.2 <= gt.time_offset <= 0.2
    rows = np.load(clip.dir / "gt" / "rows.npy")
    assert rows.shape == (30, 90, 4)
    frames = list(clip.frames())
    assert len(frames) == 30 and frames[0].shape == (90, 160, 3)
    m = gt.mask(10)
    assert m is not None and m.shape == (90, 160) and 0.02 < m.mean() < 0.5


def test_deterministic_from_seed(tmp_path):
    spec = ClipSpec("pan", 3, replace(TINY, duration_s=0.3))
    a = generate_clip(tmp_path / "a", spec, WALKSNAIL_AVATAR_PRO, procedural_scene)
    b = generate_clip(tmp_path / "b", spec, WALKSNAIL_AVATAR_PRO, procedural_scene)
    c = generate_clip(tmp_path / "c", replace(spec, seed=4), WALKSNAIL_AVATAR_PRO, procedural_scene)
    assert (a / "imu.csv").read_bytes() == (b / "imu.csv").read_bytes()
    assert np.array_equal(np.load(a / "gt" / "rows.npy"), np.load(b / "gt" / "rows.npy"))
    assert (a / "imu.csv").read_bytes() != (c / "imu.csv").read_bytes()


def test_existing_output_refused(tmp_path, clip: Clip):
    spec = ClipSpec("pan", 3, replace(TINY, duration_s=0.2))
    generate_clip(tmp_path / "x", spec, WALKSNAIL_AVATAR_PRO, procedural_scene)
    with pytest.raises(InputError, match="exists"):
        generate_clip(tmp_path / "x", spec, WALKSNAIL_AVATAR_PRO, procedural_scene)


def test_imu_integrates_back_to_ground_truth_within_its_noise(clip: Clip):
    gt = clip.gt()
    info = gt.info
    imu = clip.imu()
    t0, t1 = clip.video_span()
    sel = (imu.t + gt.time_offset >= t0 - 0.01) & (imu.t + gt.time_offset <= t1 + 0.01)
    t_imu, w = imu.t[sel], imu.gyro[sel]
    tv = t_imu + gt.time_offset
    q0 = gt.true_track().at(tv[0])
    q = integrate_gyro(t_imu, w, q0)
    err = _angle(q, gt.true_track().at(tv))
    T = tv[-1] - tv[0]
    bias = np.linalg.norm(info["gyro_bias"])
    sigma = info["gyro_noise"] * math.sqrt(3) * math.sqrt(T / info["imu_rate_hz"])  # random walk, 3 axes
    bound = bias * T + 3 * sigma + 2e-3  # + discretisation of 500 Hz sampling of a 36 Hz harmonic
    assert err.max() < bound, (err.max(), bound)
    # removing the known bias brings it down to the random walk
    q_nb = integrate_gyro(t_imu, w - np.asarray(info["gyro_bias"]), q0)
    assert _angle(q_nb, gt.true_track().at(tv)).max() < 3 * sigma + 2e-3

    # the offset is the true one: 20 ms relative rotations agree far better than with a 10 ms shift
    def rel(q):
        q = torch.as_tensor(q)
        return quat_mul(quat_conj(q[:-10]), q[10:])

    right = _angle(rel(q_nb), rel(gt.true_track().at(tv))).mean()
    wrong = _angle(rel(q_nb), rel(gt.true_track().at(tv + 0.01))).mean()
    assert right < 0.2 * wrong, (right, wrong)


def test_noise_free_body_rate_integrates_exactly():
    rng = np.random.default_rng(0)
    fm = FlightModel("open_space", FlightConfig(), rng, 3.0)
    t = np.arange(0.0, 2.0, 1 / 4000)
    q = integrate_gyro(t, fm.body_rate(t), fm.true(t[0]))
    assert _angle(q, fm.true(t)).max() < 1e-5


def test_rows_are_the_true_orientation_at_row_times(clip: Clip):
    rows = np.load(clip.dir / "gt" / "rows.npy").astype(np.float64)
    ft = clip.frame_times()
    tr = row_times(ft.t_start, clip.camera.height, clip.meta.readout)
    ref = clip.gt().true_track().at(tr)
    assert _angle(rows, ref).max() < 1e-4  # float32 storage + 2 kHz slerp
    # rolling shutter: top and bottom rows differ by about |omega| * readout
    spread = _angle(rows[:, 0], rows[:, -1])
    w = clip.gt().true_track().angular_velocity()
    assert np.median(spread) == pytest.approx(
        np.median(np.linalg.norm(w, axis=1)) * clip.meta.readout * 89 / 90, rel=0.5
    )
    assert spread.max() > 1e-3


def test_flapping_dominates_pitch_at_f0():
    rng = np.random.default_rng(5)
    cfg = FlightConfig()
    fm = FlightModel("architecture", cfg, rng, 8.0)
    t = np.arange(0, 8, 1 / 500)
    w = fm.body_rate(t)
    spec = np.abs(np.fft.rfft(w - w.mean(0), axis=0))
    f = np.fft.rfftfreq(len(t), 1 / 500)
    band = (f > 0.6 * fm.f0) & (f < 1.4 * fm.f0)
    peak = f[band][np.argmax(spec[band, 0])]
    assert abs(peak - fm.f0) < cfg.flap.drift * fm.f0 + 0.3
    energy = (spec[band] ** 2).sum(0)
    assert energy[0] > energy[1] and energy[0] > energy[2]  # X (pitch) dominates


@pytest.mark.parametrize("category", CATEGORIES)
def test_categories_have_their_maneuvers(category):
    fm = FlightModel(category, FlightConfig(), np.random.default_rng(1), 6.0)
    t = np.linspace(0, 6, 601)
    q = fm.intended(t)
    ang = _angle(q, q[:1])
    assert ang.max() > math.radians(2)  # a real maneuver
    rates = np.degrees(np.linalg.norm(np.diff(q, axis=0), axis=1) * 2 / (t[1] - t[0]))
    if category == "roll":
        assert rates.max() > 40  # large roll rates
    # intended path is smooth: angular acceleration of a maneuver (< 20 rad/s^2), not of flapping (~1e3)
    dt = t[1] - t[0]
    step = _angle(q[1:], q[:-1])
    assert np.abs(np.diff(step, 2)).max() / dt**2 < 20.0


def test_renderer_convention_pure_rotation(tmp_path):
    """Global-shutter pinhole clip without noise: warping frame k+1 by the rotation homography of the
    ground truth lands it on frame k (v_world = R(q) v_cam throughout)."""
    cam = PinholeCamera(1920, 1080, 1100.0, 1100.0, 959.5, 539.5)
    video = VideoConfig(width=320, height=180, fps=30.0, duration_s=0.5, readout_s=0.0, pixel_noise=0.0, crf=10)
    spec = ClipSpec("architecture", 11, video, imu=ImuSynthConfig())
    c = Clip.load(generate_clip(tmp_path / "g", spec, cam, procedural_scene))
    rows = np.load(c.dir / "gt" / "rows.npy").astype(np.float64)
    frames = list(c.frames())
    K = torch.tensor(c.camera.K)
    from fwstab.geometry.homography import rotation_homography

    k = 6
    q_a, q_b = torch.as_tensor(rows[k, 0]), torch.as_tensor(rows[k + 1, 0])
    H = rotation_homography(K, q_a, q_b).numpy()  # pixels of frame k -> frame k+1
    warped = cv2.warpPerspective(frames[k + 1], H, (320, 180), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    valid = cv2.warpPerspective(np.ones((180, 320), np.uint8), H, (320, 180), flags=cv2.WARP_INVERSE_MAP) > 0
    valid = cv2.erode(valid.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    a = frames[k].astype(float)
    err_aligned = np.abs(warped.astype(float) - a)[valid].mean()
    err_raw = np.abs(frames[k + 1].astype(float) - a)[valid].mean()
    moved = _angle(rows[k + 1, 0], rows[k, 0])
    assert moved > math.radians(0.3)
    assert err_aligned < 0.35 * err_raw, (err_aligned, err_raw)
    # the wrong convention (inverse rotation) does not align
    H_wrong = rotation_homography(K, q_b, q_a).numpy()
    wrong = cv2.warpPerspective(frames[k + 1], H_wrong, (320, 180), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    assert np.abs(wrong.astype(float) - a)[valid].mean() > 1.5 * err_aligned


def test_imu_orientation_string_is_applied(tmp_path):
    spec = ClipSpec("pan", 2, replace(TINY, duration_s=0.3), imu_orientation="yXZ")
    c = Clip.load(generate_clip(tmp_path / "o", spec, WALKSNAIL_AVATAR_PRO, procedural_scene))
    spec0 = replace(spec, imu_orientation="XYZ")
    c0 = Clip.load(generate_clip(tmp_path / "o0", spec0, WALKSNAIL_AVATAR_PRO, procedural_scene))
    raw = np.loadtxt(c.imu_path, delimiter=",", skiprows=1)
    raw0 = np.loadtxt(c0.imu_path, delimiter=",", skiprows=1)
    assert not np.allclose(raw[:, 1:4], raw0[:, 1:4])
    np.testing.assert_allclose(c.imu().gyro, c0.imu().gyro, atol=1e-6)


def test_plan_dataset_covers_categories_and_rejects_unknown():
    plan = plan_dataset({"train": 5, "test": 5}, CATEGORIES, seed=0)
    assert [e.category for e, _ in plan if e.split == "test"] == list(CATEGORIES)
    assert len({s for _, s in plan}) == 10
    with pytest.raises(ValueError, match="unknown category"):
        plan_dataset({"train": 1}, ["forest"])
    with pytest.raises(ValueError, match="unknown split"):
        plan_dataset({"training": 1})


def test_footage_scene_injects_jitter_into_real_footage(tmp_path):
    from _shared import shared_dir
    from fwstab.synth.scene import footage_scene

    karma = shared_dir("data", "real", "gopro-karma", "karma.mp4")
    spec = ClipSpec("open_space", 5, VideoConfig(width=214, height=120, fps=30.0, duration_s=0.5))

    def factory(category, seed, camera):
        return footage_scene(category, seed, camera, str(karma))

    c = Clip.load(generate_clip(tmp_path / "k", spec, WALKSNAIL_AVATAR_PRO, factory))
    assert c.camera.kind == "pinhole"  # the footage's pinhole, zoomed
    assert c.camera.fx == pytest.approx(214 / 2 * 1.25, rel=1e-3)
    frames = np.stack(list(c.frames())).astype(float)
    assert frames.shape == (15, 120, 214, 3)
    assert frames.std() > 20  # real content, not a blank fill
    assert np.abs(np.diff(frames, axis=0)).mean() > 2  # the jitter moves the picture

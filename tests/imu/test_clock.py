"""The IMU clock model: piecewise-linear offset, its inverse on the kept stretches, the log moved onto the video
clock (gaps kept, overlaps resolved to the earlier stretch), the compact dict form and meta.yaml's ``clock``."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from fwstab.data.clip import Clip, ClipMeta, read_meta, write_clip, write_meta
from fwstab.errors import InputError
from fwstab.geometry.camera import PinholeCamera
from fwstab.imu.clock import ClockModel, to_video_clock
from fwstab.imu.data import ImuData
from fwstab.synth.faults import TimeMap

#: offset 0.100 s at t_ref 10 s, drift +500 ppm; +0.120 s at IMU 14 s, -0.050 s at IMU 30 s
STEPPED = ClockModel((0.100, 0.220, 0.170), 500e-6, (14.0, 30.0), 10.0)


def test_offset_and_to_video_are_piecewise_linear():
    t = np.array([0.0, 10.0, 13.999, 14.0, 20.0, 30.0, 40.0])
    want = np.array([0.100 - 0.005, 0.100, 0.100 + 0.0019995, 0.220 + 0.002, 0.220 + 0.005, 0.170 + 0.010, 0.185])
    np.testing.assert_allclose(STEPPED.offset(t), want, atol=1e-12)
    np.testing.assert_allclose(STEPPED.to_video(t), t + want, atol=1e-12)
    np.testing.assert_allclose(STEPPED.step_sizes, [0.120, -0.050], atol=1e-15)
    assert STEPPED.segment(np.array([13.0, 14.0, 29.9, 30.0])).tolist() == [0, 1, 1, 2]
    np.testing.assert_allclose(STEPPED.step_t_video(), [14.102, 30.230], atol=1e-12)  # just before each jump
    c = ClockModel.constant(0.021)
    assert c.is_constant and not STEPPED.is_constant
    np.testing.assert_allclose(c.to_video(np.array([1.0, 2.0])), [1.021, 2.021])


def test_the_same_map_as_the_synthetic_truth():
    """The synthetic generator's TimeMap is this model with t_ref 0 and cumulated step sizes."""
    tm = TimeMap(-0.05, 800e-6, (4.0, 9.0), (0.08, -0.2))
    m = ClockModel((-0.05, 0.03, -0.17), 800e-6, (4.0, 9.0), 0.0)
    t = np.linspace(-1.0, 15.0, 5001)
    np.testing.assert_allclose(m.to_video(t), tm(t), atol=1e-12)
    np.testing.assert_allclose(m.step_t_video(), tm.step_t_video(), atol=1e-12)


def test_to_imu_inverts_on_the_kept_stretches_and_leaves_gaps():
    # domains: segment 0 up to 14.102; a gap to 14.222; segment 1 up to 30.230; segment 2 from 30.230 (the
    # earlier stretch kept over the 50 ms it measures again)
    lo_hi = STEPPED.domains()
    np.testing.assert_allclose([lo_hi[0][1], lo_hi[1][0], lo_hi[1][1], lo_hi[2][0]], [14.102, 14.222, 30.230, 30.230])
    tv = np.array([5.0, 14.1, 14.15, 14.3, 30.2, 30.25])
    ti = STEPPED.to_imu(tv)
    assert np.isnan(ti[2])  # inside the gap the positive step leaves
    ok = np.isfinite(ti)
    np.testing.assert_allclose(STEPPED.to_video(ti[ok]), tv[ok], atol=1e-12)
    np.testing.assert_array_equal(STEPPED.segment(ti[ok]), [0, 0, 1, 1, 2])


def test_to_video_clock_keeps_the_earlier_stretch_and_the_gap():
    t = np.arange(0.0, 40.0, 0.002)
    g = np.stack([t, -t, 2 * t], axis=1)
    imu = ImuData(t, g, g * 0.5)
    v = to_video_clock(imu, STEPPED)
    assert (np.diff(v.t) > 0).all()
    # every kept sample sits at the video time its own IMU time measures
    src = np.searchsorted(t, v.gyro[:, 0] - 1e-9)  # gyro x = the sample's IMU time
    np.testing.assert_allclose(v.t, STEPPED.to_video(t[src]), atol=1e-12)
    np.testing.assert_array_equal(v.accel, v.gyro * 0.5)
    # the positive step: nothing between 14.102 and 14.222 s of video time
    assert not ((v.t > 14.1021) & (v.t < 14.2219)).any()
    # the negative step: the earlier stretch ends at IMU 29.998 s = video 30.227999 s; the later one starts at
    # video 30.180 s, so its samples up to IMU 30.046 s (24 of them) measure video time already kept: dropped
    assert len(t) - len(v.t) == 24
    assert not ((v.gyro[:, 0] > 29.999) & (v.gyro[:, 0] < 30.0479)).any() and np.isclose(v.gyro[:, 0], 30.048).any()
    k = int(np.searchsorted(v.gyro[:, 0], 30.0))
    assert v.gyro[k - 1, 0] < 30.0 <= v.gyro[k, 0] and v.t[k] - v.t[k - 1] < 0.0021
    # a constant model is a shift
    c = to_video_clock(imu, ClockModel.constant(0.3))
    np.testing.assert_allclose(c.t, t + 0.3)


def test_the_dict_form_round_trips_and_bad_ones_are_one_line_errors():
    d = STEPPED.to_dict()
    assert d == {
        "offsets_s": [0.1, 0.22, 0.17],
        "drift_ppm": pytest.approx(500.0),
        "steps_t_imu": [14.0, 30.0],
        "t_ref": 10.0,
    }
    assert yaml.safe_load(yaml.safe_dump(d)) == d
    back = ClockModel.from_dict(d)
    np.testing.assert_allclose(back.to_video(np.arange(40.0)), STEPPED.to_video(np.arange(40.0)), atol=1e-15)
    arr = ClockModel.from_dict({k: np.asarray(v) for k, v in d.items()})  # as read back from an npz
    assert arr == back
    with pytest.raises(InputError, match=r"meta\.yaml: clock must be a mapping"):
        ClockModel.from_dict([1, 2], "meta.yaml")
    with pytest.raises(InputError, match="unknown key"):
        ClockModel.from_dict({"offsets_s": [0.1], "drift": 1.0})
    with pytest.raises(InputError, match="one offset more than steps"):
        ClockModel.from_dict({"offsets_s": [0.1], "steps_t_imu": [3.0]})
    with pytest.raises(InputError, match="increasing"):
        ClockModel.from_dict({"offsets_s": [0.1, 0.2, 0.3], "steps_t_imu": [3.0, 2.0]})


def test_describe_names_the_offset_at_the_video_start_and_each_step():
    off, parts = STEPPED.describe(0.0)
    assert off == pytest.approx(0.100 + 500e-6 * (-0.0951 / 1.0005 - 10.0), abs=1e-6)
    assert parts == ["drift +500 ppm", "2 steps: +120.0 ms at 14.10 s, -50.0 ms at 30.23 s"]
    assert ClockModel.constant(0.02).describe(1.0) == (pytest.approx(0.02), [])


def test_meta_yaml_clock_maps_the_clips_imu(tmp_path):
    cam = PinholeCamera(64, 48, 50.0, 50.0, 31.5, 23.5)
    t = np.arange(0.0, 4.0, 0.002)
    imu = ImuData(t, np.stack([t, t, t], axis=1))
    clip_dir = write_clip(tmp_path / "c", ClipMeta(camera=cam), imu)
    assert "clock" not in yaml.safe_load((clip_dir / "meta.yaml").read_text())  # none: meta.yaml as before
    model = ClockModel((0.01, -0.03), 1e-3, (2.0,), 0.0)
    write_meta(clip_dir / "meta.yaml", ClipMeta(camera=cam, clock=model))
    meta = read_meta(clip_dir / "meta.yaml")
    assert meta.clock == model and meta.time_offset == 0.0
    got = Clip(clip_dir, meta).imu()
    np.testing.assert_allclose(got.t, to_video_clock(imu, model).t, atol=1e-9)
    assert len(got) < len(imu)  # the 40 ms the later stretch measures again
    d = yaml.safe_load((clip_dir / "meta.yaml").read_text())
    d["time_offset"] = 0.02
    (clip_dir / "meta.yaml").write_text(yaml.safe_dump(d))
    with pytest.raises(InputError, match="a clock model and a non-zero time_offset"):
        read_meta(clip_dir / "meta.yaml")

"""IMU-log and lens-profile readers: gcsv, telemetry-parser, DeepFVS, the paper's raw log, Gyroflow lens JSON.

Real-file facts asserted here (measured on ../shared/data/real):

- karma.mp4 (GoPro HERO5 Black, GPMF): gyro 4795 samples at 397.5 Hz over 12.06 s, accelerometer 2397
  samples at 198.8 Hz (the data README's "~369 / ~185 Hz" divide by 13 s, the number of 1 s GPMF chunks);
  |a| = 9.79 m/s^2 on average, gravity on component 0 (the GPMF "z" = up axis) -> orientation "YxZ".
- DeepFVS sample: gyro 2024 samples at 204.7 Hz (t in us, same clock as the frames' ns), 588 frames at
  60.0 fps (median; a few dropped frames), readout 15.98 ms, 9.88 s.
"""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from _shared import shared_dir
from fwstab.data.clip import meta_from_dict
from fwstab.errors import InputError
from fwstab.geometry.camera import FisheyeCamera, PinholeCamera
from fwstab.imu.axes import orientation_matrix
from fwstab.imu.data import ImuData
from fwstab.io.deepfvs import DEEPFVS_ORIENTATION, read_deepfvs
from fwstab.io.fwstab_log import ACCEL_SCALE, GYRO_SCALE, read_fwstab_log, write_fwstab_log
from fwstab.io.gcsv import G, read_gcsv, write_gcsv
from fwstab.io.lens_profile import read_lens_profile
from fwstab.io.telemetry import read_telemetry, split_gyro_accel

GS, AS = 0.00053263221, 0.00012207031


def synth_imu(n: int = 1000, rate: float = 500.0, t0: float = 0.0, accel: bool = True) -> ImuData:
    t = t0 + np.arange(n) / rate
    gyro = np.c_[0.8 * np.sin(2 * np.pi * 7 * t), 0.3 * np.cos(2 * np.pi * 3 * t), 0.05 * t]
    acc = np.c_[0.5 * np.sin(t), -G + 0.2 * np.cos(9 * t), 0.1 * t] if accel else None
    return ImuData(t, gyro, acc)


def names_file(err: pytest.ExceptionInfo, path) -> None:
    assert str(err.value).startswith(f"{path}: "), str(err.value)


# ------------------------------------------------------------------------------------------------ gcsv
def test_gcsv_round_trip_counts(tmp_path):
    imu = synth_imu()
    p = write_gcsv(tmp_path / "a.gcsv", imu, "yXZ", vendor="test", readout=0.01001, gscale=GS, ascale=AS, tscale=0.001)
    text = p.read_text().splitlines()
    assert text[:4] == ["GYROFLOW IMU LOG", "version,1.3", "id,fwstab", "orientation,yXZ"]
    assert "t,gx,gy,gz,ax,ay,az" in text and text[-1].split(",")[0] == "1998"  # ms counts at 500 Hz
    log = read_gcsv(p)
    assert log.orientation == "yXZ" and log.readout == pytest.approx(0.01001)
    assert log.metadata["vendor"] == "test"
    np.testing.assert_allclose(log.imu.t, imu.t, atol=1e-12)
    assert np.abs(log.imu.gyro - imu.gyro).max() <= GS / 2 + 1e-12  # half a count
    assert np.abs(log.imu.accel - imu.accel).max() <= AS * G / 2 + 1e-9
    assert log.imu.rate_hz == pytest.approx(500.0)


def test_gcsv_round_trip_floats_and_no_accel(tmp_path):
    imu = synth_imu(accel=False)
    log = read_gcsv(write_gcsv(tmp_path / "b.gcsv", imu, "Xyz", header="CAMERA IMU LOG"))
    assert log.orientation == "Xyz" and log.imu.accel is None and log.readout is None
    np.testing.assert_allclose(log.imu.gyro, imu.gyro, rtol=1e-9)
    np.testing.assert_allclose(log.imu.t, imu.t, atol=1e-9)


def test_gcsv_scales_and_tscale_required(tmp_path):
    p = tmp_path / "c.gcsv"
    body = "t,gx,gy,gz,ax,ay,az\n" + "".join(f"{k},2,4,6,4,0,-4\n" for k in range(0, 40, 2))
    p.write_text("GYROFLOW IMU LOG\nversion,1.3\nid,x\norientation,XYZ\nnote,a,b\ngscale,0.5\nascale,0.25\n" + body)
    with pytest.raises(InputError, match="no 'tscale' line"):  # read as ms it was a 0.5 Hz IMU
        read_gcsv(p)
    p.write_text(p.read_text().replace("gscale,0.5", "tscale,0.0005\ngscale,0.5"))
    log = read_gcsv(p)
    np.testing.assert_allclose(log.imu.t[:3], [0, 0.001, 0.002])
    np.testing.assert_allclose(log.imu.gyro[0], [1, 2, 3])
    np.testing.assert_allclose(log.imu.accel[0], [G, 0, -G])  # 4 * 0.25 g
    assert log.metadata["note"] == "a,b"
    assert read_gcsv(p, orientation="yXZ").orientation == "yXZ"  # override
    p.write_text(p.read_text().replace("orientation,XYZ\n", ""))
    assert read_gcsv(p).orientation is None  # no orientation line: unknown (the sync searches it)


ROWS = "0,1,2,3\n1,1,2,3\n"
GOOD_HDR = "GYROFLOW IMU LOG\nversion,1.3\nid,x\norientation,XYZ\ntscale,0.001\ngscale,1\nt,gx,gy,gz\n"


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "empty"),
        ("t,gx,gy,gz\n0,1,2,3\n", "first line"),
        (GOOD_HDR, "no samples"),
        (GOOD_HDR + "0,1,2,3\n1,nan,2,3\n", "NaN"),
        (GOOD_HDR + "0,1,2,3\n2,1,2,3\n1,1,2,3\n", "not increasing"),
        (GOOD_HDR + "0,1,2,3\n1,1,2,3\n1,1,2,3\n", "duplicate"),
        (GOOD_HDR + "0,1,2,3\n1,1,x,3\n", "unparsable"),
        (GOOD_HDR + "0,1,2,3\n1,1,2\n", "unparsable|columns"),
        (GOOD_HDR.replace("orientation,XYZ", "orientation,XYQ") + ROWS, "orientation"),
        (GOOD_HDR.replace("gscale,1\n", "") + ROWS, "gscale"),
        (GOOD_HDR.replace("t,gx,gy,gz", "t,gx,gz,gy") + ROWS, "column header"),
        (
            GOOD_HDR.replace("id,x\n", "frame_readout_time,10\nframe_readout_direction,1\n") + "0,1,2,3\n1,1,2,3\n",
            "direction",
        ),
        (GOOD_HDR.replace("t,gx,gy,gz", "t,gx,gy,gz,ax,ay,az") + "0,1,2,3,0,0,1\n1,1,2,3,0,0,1\n", "ascale"),
    ],
)
def test_gcsv_bad_input_names_the_file(tmp_path, text, match):
    p = tmp_path / "bad.gcsv"
    p.write_text(text)
    with pytest.raises(InputError, match=match) as e:
        read_gcsv(p)
    names_file(e, p)


def test_gcsv_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found") as e:
        read_gcsv(tmp_path / "nope.gcsv")
    names_file(e, tmp_path / "nope.gcsv")


# ---------------------------------------------------------------------------------------- lens profile
WALKSNAIL = {
    "name": "Walksnail_Avatar Pro_wide_1080p_16by9",
    "calibrated_by": "test",
    "camera_brand": "Walksnail",
    "camera_model": "Avatar Pro",
    "lens_model": "wide",
    "calib_dimension": {"w": 1920, "h": 1080},
    "orig_dimension": {"w": 1920, "h": 1080},
    "frame_readout_time": 10.01,
    "use_opencv_fisheye": True,
    "fisheye_params": {
        "RMS_error": 0.5,
        "camera_matrix": [[940.0, 0.0, 913.0], [0.0, 941.0, 562.0], [0.0, 0.0, 1.0]],
        "distortion_coeffs": [-0.044, 0.022, -0.026, 0.008],
    },
    "use_opencv_standard": False,
    "calib_params": {},
}


def write_json(path, d):
    path.write_text(json.dumps(d))
    return path


def test_lens_profile_fisheye(tmp_path):
    prof = read_lens_profile(write_json(tmp_path / "w.json", WALKSNAIL))
    cam = prof.camera
    assert isinstance(cam, FisheyeCamera)
    assert (cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy) == (1920, 1080, 940.0, 941.0, 913.0, 562.0)
    assert cam.dist == (-0.044, 0.022, -0.026, 0.008)
    assert prof.readout == pytest.approx(0.01001) and prof.name == WALKSNAIL["name"]
    assert prof.raw["calibrated_by"] == "test"
    g = read_lens_profile(tmp_path / "w.json", principal_point="gyroflow").camera
    assert (g.cx, g.cy) == (960.0, 540.0)  # Gyroflow's own rule unless "asymmetrical"


def test_lens_profile_variants(tmp_path):
    d = dict(WALKSNAIL, distortion_model="opencv_standard", frame_readout_time=None, crop=2.0)
    d["fisheye_params"] = {
        "camera_matrix": WALKSNAIL["fisheye_params"]["camera_matrix"],
        "distortion_coeffs": [0.1, -0.01, 0.001, 0.002],
    }
    prof = read_lens_profile(write_json(tmp_path / "s.json", d))
    assert isinstance(prof.camera, PinholeCamera) and prof.camera.dist == (0.1, -0.01, 0.001, 0.002, 0.0)
    assert prof.camera.fx == 470.0 and prof.readout == 0.0  # crop divides f; null readout -> 0
    legacy = dict(WALKSNAIL, use_opencv_fisheye=False, use_opencv_standard=True, name="")
    legacy["calib_params"] = {
        "camera_matrix": [[500, 0, 320], [0, 500, 240], [0, 0, 1]],
        "distortion_coeffs": [0.1, 0, 0, 0, 0],
    }
    prof = read_lens_profile(write_json(tmp_path / "l.json", legacy))
    assert isinstance(prof.camera, PinholeCamera) and prof.camera.fx == 500
    assert prof.name == "Walksnail Avatar Pro wide"


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: d.pop("calib_dimension"), "calib_dimension"),
        (lambda d: d.pop("fisheye_params"), "fisheye_params"),
        (lambda d: d["fisheye_params"].update(camera_matrix=[[1, 0], [0, 1]]), "3x3"),
        (lambda d: d["fisheye_params"].update(distortion_coeffs=[0.1, 0.2]), "4 distortion"),
        (lambda d: d.update(distortion_model="poly3"), "not supported"),
        (lambda d: d.update(frame_readout_time="fast"), "frame_readout_time"),
        (lambda d: d.update(input_horizontal_stretch=1.33), "stretch"),
    ],
)
def test_lens_profile_bad_fields(tmp_path, mutate, match):
    d = json.loads(json.dumps(WALKSNAIL))
    mutate(d)
    p = write_json(tmp_path / "bad.json", d)
    with pytest.raises(InputError, match=match) as e:
        read_lens_profile(p)
    names_file(e, p)


def test_lens_profile_missing_empty_and_bad_json(tmp_path):
    for p, text, match in [
        (tmp_path / "none.json", None, "not found"),
        (tmp_path / "e.json", "", "empty"),
        (tmp_path / "j.json", '{"calib_dimension": ', "invalid JSON"),
    ]:
        if text is not None:
            p.write_text(text)
        with pytest.raises(InputError, match=match) as e:
            read_lens_profile(p)
        names_file(e, p)


def test_meta_lens_profile_reference(tmp_path):
    write_json(tmp_path / "lens.json", WALKSNAIL)
    meta = meta_from_dict(
        {"camera": {"lens_profile": "lens.json", "width": 960, "height": 540}}, tmp_path / "meta.yaml"
    )
    assert meta.camera.width == 960 and meta.camera.fx == pytest.approx(470.0)
    assert meta.readout == pytest.approx(0.01001)


# ---------------------------------------------------------------------------------- telemetry-parser
def test_telemetry_karma_rates_units_orientation():
    karma = shared_dir("data", "real", "gopro-karma", "karma.mp4")
    log = read_telemetry(karma)
    imu = log.imu
    assert log.camera == "GoPro" and "HERO5" in log.model and log.orientation == "YxZ"
    assert len(imu) == 4795 and imu.rate_hz == pytest.approx(397.5, rel=0.02)
    assert log.metadata["accel_rate_hz"] == pytest.approx(198.8, rel=0.02) and log.metadata["accel_retimed"]
    assert imu.t[0] == 0.0 and imu.duration == pytest.approx(12.06, abs=0.05)  # the video: 362 / 29.97 s
    w = np.linalg.norm(imu.gyro, axis=1)
    assert 0.01 < w.mean() < 1.0 and w.max() < 5.0  # rad/s (deg/s would be ~57x larger)
    a = np.linalg.norm(imu.accel, axis=1)
    assert a.mean() == pytest.approx(9.8, abs=0.2)
    assert imu.accel[:, 0].mean() > 9.0  # gravity on the GPMF up axis (component 0)
    cam_acc = imu.oriented(log.orientation).accel.mean(axis=0)
    assert cam_acc[1] < -9.0  # camera y points down: specific force -g along it when level


def test_split_gyro_accel_retimes_index_shared_rows():
    # two 1 s chunks: 4 gyro rows each, accelerometer in the first 2 rows of each (half rate)
    t = np.arange(8) * 0.25
    g = np.ones((8, 3))
    a = np.full((8, 3), np.nan)
    a[[0, 1, 4, 5]] = [[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3]]
    gyro, acc, retimed = split_gyro_accel(t, g, a, counts=[(4, 2), (4, 2)])
    assert retimed and len(gyro) == 8
    np.testing.assert_allclose(acc.t, [0, 0.5, 1.0, 1.5])
    _, acc2, _ = split_gyro_accel(t, g, a)  # same chunks from the row pattern alone
    np.testing.assert_allclose(acc2.t, acc.t)
    same = np.ones((3, 3))
    _, acc3, r3 = split_gyro_accel(np.arange(3.0), same, same)
    assert not r3 and len(acc3) == 3


def test_telemetry_bad_files(tmp_path):
    for p, content, match in [
        (tmp_path / "none.mp4", None, "not found"),
        (tmp_path / "empty.mp4", b"", "empty"),
        (tmp_path / "text.mp4", b"not a video at all\n" * 10, "telemetry-parser"),
    ]:
        if content is not None:
            p.write_bytes(content)
        with pytest.raises(InputError, match=match) as e:
            read_telemetry(p)
        names_file(e, p)


# -------------------------------------------------------------------------------------------- DeepFVS
def test_deepfvs_sample():
    folder = shared_dir("data", "real", "deepfvs-sample")
    log = read_deepfvs(folder)
    imu, ft = log.imu, log.frames
    assert len(imu) == 2024 and imu.rate_hz == pytest.approx(205, rel=0.02)
    assert len(ft) == 588 and log.fps == pytest.approx(60.0, abs=0.1)
    assert log.readout == pytest.approx(0.01598) and ft.readout[0] == pytest.approx(0.01598, rel=1e-4)
    assert ft.exposure[0] == pytest.approx(1.266e-3, rel=1e-3)
    assert ft.t_start[0] == 0.0 and ft.t_start[-1] == pytest.approx(9.877, abs=0.01)
    assert imu.duration == pytest.approx(9.88, abs=0.02)
    # one clock: the gyro (us) spans the frames (ns) to within one gyro sample at either end
    period = 1.0 / imu.rate_hz
    assert -period < imu.t[0] - ft.t_start[0] < period
    assert imu.t[-1] > ft.t_start[-1] and imu.t[-1] - (ft.t_start[-1] + log.readout) > -period
    cam = log.camera
    assert isinstance(cam, PinholeCamera) and (cam.width, cam.height) == (1920, 1080)
    assert cam.fx == pytest.approx(1920 / 1.27) and (cam.cx, cam.cy) == (959.5, 539.5)
    assert log.orientation == DEEPFVS_ORIENTATION == "yxz"
    assert np.linalg.det(orientation_matrix(log.orientation)) == pytest.approx(1.0)  # a proper rotation
    assert len(log.ois.t) == 2564 and log.ois.t[0] < 0.01 and log.ois.t[-1] > ft.t_start[-1]
    np.testing.assert_allclose(log.ois.principal_point_shift(4032, 2272)[0], log.ois.shift[0])
    raw = read_deepfvs(folder, exposure_shift=0.0).frames.t_start
    # rebased to frame 0 either way; the shift is half of each frame's exposure
    np.testing.assert_allclose(raw - ft.t_start, 0.5 * (ft.exposure - ft.exposure[0]), atol=1e-12)
    assert read_deepfvs(folder, width=None).camera is None


def test_deepfvs_bad_folders(tmp_path):
    src = shared_dir("data", "real", "deepfvs-sample")
    with pytest.raises(InputError, match="not found") as e:
        read_deepfvs(tmp_path / "nope")
    names_file(e, tmp_path / "nope")
    d = tmp_path / "clip"
    d.mkdir()
    for f in src.glob("frame_timestamps_*.txt"):
        shutil.copy(f, d / f.name)
    with pytest.raises(InputError, match="gyro_log") as e:
        read_deepfvs(d)
    names_file(e, d)
    gyro = next(src.glob("gyro_log_*.txt"))
    lines = gyro.read_text().splitlines()
    lines[5] = "1639522126 nan 0.1 0.1 1639528883 9940"
    (d / gyro.name).write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="NaN") as e:
        read_deepfvs(d)
    names_file(e, d / gyro.name)


# ----------------------------------------------------------------------------------- paper's raw log
def test_fwstab_log_round_trip_counts(tmp_path):
    imu = synth_imu()
    p = write_fwstab_log(tmp_path / "log.csv", imu)
    assert p.read_text().splitlines()[0] == "t,gx,gy,gz,ax,ay,az"
    log = read_fwstab_log(p)
    assert log.orientation == "yXZ" and log.metadata["format"] == "table"
    np.testing.assert_allclose(log.imu.t, imu.t, atol=1e-12)
    assert np.abs(log.imu.gyro - imu.gyro).max() <= GYRO_SCALE / 2 + 1e-12
    assert np.abs(log.imu.accel - imu.accel).max() <= ACCEL_SCALE * G / 2 + 1e-9
    assert ACCEL_SCALE == pytest.approx(1 / 8192, rel=1e-8)


def test_fwstab_log_columns_and_scales(tmp_path):
    # headerless, whitespace separated, gyro before a skipped column and time last; custom scales
    counts = np.array([[10, 20, 30, 7, 8192, 0, 0, 0], [11, 21, 31, 7, 8192, 0, 0, 2]])
    p = tmp_path / "raw.txt"
    np.savetxt(p, counts, fmt="%d")
    log = read_fwstab_log(p, columns=["gx", "gy", "gz", "-", "ax", "ay", "az", "t"], tscale=0.005, gscale=0.1)
    np.testing.assert_allclose(log.imu.t, [0.0, 0.01])
    np.testing.assert_allclose(log.imu.gyro[0], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(log.imu.accel[0], [G * 8192 * ACCEL_SCALE, 0, 0])
    # a .gcsv is read as one, the file's scales winning, the paper's filling what is missing
    imu = synth_imu()
    g = write_gcsv(tmp_path / "w.gcsv", imu, "yXZ", gscale=GS, ascale=AS)
    txt = g.read_text().replace(f"gscale,{GS:.12g}\n", "")
    g.write_text(txt)
    log = read_fwstab_log(g)
    assert log.metadata["format"] == "gcsv" and np.abs(log.imu.gyro - imu.gyro).max() <= GS / 2 + 1e-12


@pytest.mark.parametrize(
    "text, kw, match",
    [
        ("", {}, "empty"),
        ("t,gx,gy\n0,1,2\n", {}, "'gz'"),
        ("t,gx,gy,gz,ax\n0,1,2,3,4\n", {}, "accelerometer"),
        ("0,1,2,3\n", {}, "columns"),
        ("0,1,2,3,4,5,6\n0,1,2,3,4,5,6\n", {}, "duplicate"),
        ("0,1,2,3,4,5,6\n", {"orientation": "XXZ"}, "orientation"),
    ],
)
def test_fwstab_log_bad_input(tmp_path, text, kw, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=match) as e:
        read_fwstab_log(p, **kw)
    names_file(e, p)


def test_paper_scale_factors_are_gcsv_full_scales():
    assert GYRO_SCALE == pytest.approx(1000 * math.pi / 180 / 2**15, rel=1e-7)  # +-1000 deg/s, 16 bit
    assert ACCEL_SCALE == 4 / 2**15  # +-4 g, 16 bit


# ------------------------------------------------------------------------------------------- layering

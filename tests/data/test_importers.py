"""Importers write clips that Clip.load reads back; bad input fails with one line naming the file."""

from __future__ import annotations

import functools
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from hydra import compose, initialize_config_module
from hydra.errors import ConfigCompositionException
from hydra.utils import instantiate

from _shared import shared_dir
from fwstab.apps import import_recording as import_app
from fwstab.data.clip import Clip, read_imu_csv
from fwstab.data.importers import (
    LOADERS,
    FormatLog,
    RecordingOptions,
    import_recording,
    load_csv,
    load_deepfvs,
    load_fwstab_log,
    load_gcsv,
    load_recording,
    load_telemetry,
    write_recording,
)
from fwstab.errors import InputError
from fwstab.geometry.camera import WALKSNAIL_READOUT_S, FisheyeCamera, PinholeCamera
from fwstab.imu.data import ImuData
from fwstab.io.fwstab_log import write_fwstab_log
from fwstab.io.gcsv import G, write_gcsv
from fwstab.io.video import VideoWriter

W, H = 64, 36
LENS = {"model": "pinhole", "fx": 50.0, "fy": 50.0, "cx": 31.5, "cy": 17.5}
PROFILE = {
    "name": "test fisheye",
    "calib_dimension": {"w": 1920, "h": 1080},
    "frame_readout_time": 8.0,
    "fisheye_params": {
        "camera_matrix": [[960.0, 0.0, 959.5], [0.0, 960.0, 539.5], [0.0, 0.0, 1.0]],
        "distortion_coeffs": [0.01, 0.0, 0.0, 0.0],
    },
}


def make_video(path: Path, n: int = 30, fps: float = 30, w: int = W, h: int = H) -> Path:
    with VideoWriter(path, w, h, fps) as vw:
        for i in range(n):
            vw.write(np.full((h, w, 3), (i * 7) % 256, np.uint8))
    return path


def synth_imu(t0: float = -0.05, t1: float = 1.1, rate: float = 500.0) -> ImuData:
    t = np.arange(t0, t1, 1.0 / rate)
    return ImuData(t, np.c_[np.sin(t), 0.5 * np.cos(3 * t), 0.1 * t], np.c_[0.1 * t, -G + 0 * t, 0.2 + 0 * t])


def sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.fixture
def rec(tmp_path):
    """A 1 s, 30 fps video and a 500 Hz gcsv that covers it."""
    video = make_video(tmp_path / "flight.mp4")
    imu = synth_imu()
    gcsv = write_gcsv(tmp_path / "flight.gcsv", imu, "yXZ", gscale=0.00053263221, ascale=1 / 8192, readout=0.01)
    return tmp_path, video, gcsv, imu


def names_file(err: pytest.ExceptionInfo, path) -> None:
    assert str(err.value).startswith(f"{path}: "), str(err.value)


# --------------------------------------------------------------------------------------- happy paths
def test_import_gcsv_round_trip(rec):
    d, video, gcsv, imu = rec
    before = sha(video), sha(gcsv)
    out = import_recording(
        load_gcsv, d / "clips" / "c1", RecordingOptions(video=video, lens=LENS), imu=gcsv, category="sky"
    )
    assert (sha(video), sha(gcsv)) == before  # inputs untouched
    clip = Clip.load(out)
    m = clip.meta
    assert m.fps == pytest.approx(30.0) and clip.n_frames == 30 and m.video == "video.mp4"
    assert m.imu_orientation == "yXZ" and m.readout == pytest.approx(0.01) and m.category == "sky"
    assert isinstance(m.camera, PinholeCamera) and (m.camera.width, m.camera.height) == (W, H)
    assert m.extra["import"]["format"] == "gcsv" and m.extra["import"]["orientation_source"] == "gcsv header"
    raw = read_imu_csv(out / "imu.csv")  # raw IMU axes, SI
    assert len(raw) == len(imu) and np.abs(raw.gyro - imu.gyro).max() < 3e-4
    np.testing.assert_allclose(clip.imu().gyro, raw.oriented("yXZ").gyro)  # orientation applied on read
    clip.orientation_track()  # the IMU covers the video


def test_lens_profile_scaled_to_video_and_its_readout(rec):
    d, video, gcsv, _ = rec
    lens = d / "lens.json"
    lens.write_text(json.dumps(PROFILE))
    f = load_recording(load_gcsv, gcsv, RecordingOptions(video=video, lens=lens, readout=None))
    cam = f.camera
    assert isinstance(cam, FisheyeCamera) and (cam.width, cam.height) == (W, H)
    assert cam.fx == pytest.approx(960 * W / 1920) and cam.cx == pytest.approx((959.5 + 0.5) * W / 1920 - 0.5)
    assert f.readout == pytest.approx(0.01)  # the gcsv's own readout wins over the lens profile's
    g = load_recording(
        load_gcsv, gcsv, RecordingOptions(video=video, lens={"lens_profile": str(lens), "readout": 0.02})
    )
    assert g.readout == pytest.approx(0.01) and g.camera == cam
    h = load_recording(load_gcsv, gcsv, RecordingOptions(video=video, lens=lens, readout=0.005))
    assert h.readout == 0.005 and h.extra["readout_source"] == "argument"
    bad = dict(PROFILE, calib_dimension={"w": 1440, "h": 1080})
    lens.write_text(json.dumps(bad))
    with pytest.raises(InputError, match="aspect ratio") as e:
        load_recording(load_gcsv, gcsv, RecordingOptions(video=video, lens=lens))
    names_file(e, lens)


def test_import_fwstab_log_defaults_to_walksnail(rec):
    d, video, _, imu = rec
    log = write_fwstab_log(d / "raw.csv", imu)
    out = import_recording(load_fwstab_log, d / "c2", RecordingOptions(video=video), imu=log)
    m = Clip.load(out).meta
    assert m.imu_orientation == "yXZ" and m.readout == pytest.approx(WALKSNAIL_READOUT_S)
    assert isinstance(m.camera, FisheyeCamera) and m.camera.width == W
    assert m.camera.fx == pytest.approx(940.0 * W / 1920)
    assert np.abs(read_imu_csv(out / "imu.csv").accel - imu.accel).max() < 1e-3


def test_import_plain_csv_units(rec):
    d, video, _, imu = rec
    p = d / "user.csv"
    data = np.c_[imu.t * 1000, np.degrees(imu.gyro)]
    np.savetxt(p, data, delimiter=",", header="time,gyro_x,gyro_y,gyro_z", comments="")
    out = import_recording(
        load_csv,
        d / "c3",
        RecordingOptions(video=video, lens=LENS, orientation="Xyz"),
        imu=p,
        gyro_unit="deg/s",
        time_unit="ms",
    )
    clip = Clip.load(out)
    raw = read_imu_csv(out / "imu.csv")
    np.testing.assert_allclose(raw.t, imu.t, atol=1e-9)
    np.testing.assert_allclose(raw.gyro, imu.gyro, rtol=1e-6, atol=1e-9)
    assert raw.accel is None and clip.meta.imu_orientation == "Xyz"
    assert clip.meta.extra["import"]["units"]["gyro"] == "deg/s"
    with pytest.raises(InputError, match="gyro_unit") as e:
        import_recording(load_csv, d / "c4", RecordingOptions(video=video, lens=LENS), imu=p, gyro_unit="rpm")
    names_file(e, p)


def test_import_telemetry_karma(tmp_path):
    karma = shared_dir("data", "real", "gopro-karma", "karma.mp4")
    lens = {"model": "fisheye", "fx": 300.0, "fy": 300.0, "cx": 426.5, "cy": 239.5, "dist": [0, 0, 0, 0]}
    out = import_recording(load_telemetry, tmp_path / "karma", RecordingOptions(video=karma, lens=lens))
    clip = Clip.load(out)
    assert clip.meta.fps == pytest.approx(29.97, abs=0.01) and clip.n_frames == 362
    assert clip.meta.imu_orientation == "YxZ"
    assert "known camera" in clip.meta.extra["import"]["orientation_source"]
    imu = read_imu_csv(out / "imu.csv")
    assert imu.rate_hz == pytest.approx(397.5, rel=0.02) and imu.accel is not None
    assert clip.meta.extra["import"]["accel_rate_hz"] == pytest.approx(198.8, rel=0.02)


def test_deepfvs_without_video_then_with_one(tmp_path):
    folder = shared_dir("data", "real", "deepfvs-sample")
    f = load_recording(load_deepfvs, folder)
    assert f.video is None and len(f.frame_times) == 588 and f.orientation == "yxz"
    assert f.camera.fx == pytest.approx(1920 / 1.27) and f.readout == pytest.approx(0.01598)
    assert "ois.csv" in f.side_files
    with pytest.raises(InputError, match="needs its video") as e:
        write_recording(f, tmp_path / "x")
    names_file(e, folder)
    assert not (tmp_path / "x").exists()
    video = make_video(tmp_path / "v.mp4", n=588, fps=60, w=32, h=18)
    out = import_recording(load_deepfvs, tmp_path / "dfvs", RecordingOptions(video=video), imu=folder)
    clip = Clip.load(out)
    ft = clip.frame_times()  # from frames.csv: the log's times, not the container's
    assert len(ft) == 588 and ft.t_start[3] - ft.t_start[2] == pytest.approx(0.0333, abs=1e-3)
    assert ft.readout[0] == pytest.approx(0.01598, rel=1e-4)
    assert clip.camera.fx == pytest.approx(32 / 1.27) and clip.meta.readout == pytest.approx(0.01598)
    assert (out / "ois.csv").read_text().startswith("t,shift_x,shift_y,frame_id\n")
    # the gyro starts 4.6 ms after frame 0: inside the default tolerance (2 samples), not with none
    with pytest.raises(InputError, match="covers") as e:
        import_recording(
            load_deepfvs, tmp_path / "strict", RecordingOptions(video=video), imu=folder, coverage_tolerance=0.0
        )
    names_file(e, folder)
    short = make_video(tmp_path / "short.mp4", n=100, fps=60, w=32, h=18)
    with pytest.raises(InputError, match="588") as e:
        import_recording(load_deepfvs, tmp_path / "short", RecordingOptions(video=short), imu=folder)
    names_file(e, short)


def test_loaders_read_the_format_only_and_the_core_applies_the_options(rec):
    d, video, gcsv, imu = rec
    log = load_gcsv(gcsv)  # what the file says
    assert isinstance(log, FormatLog) and log.format == "gcsv" and log.path == gcsv and len(log.imu) == len(imu)
    assert (log.orientation, log.orientation_from, log.readout, log.camera) == ("yXZ", "gcsv header", 0.01, None)
    r = load_recording(load_gcsv, gcsv, RecordingOptions(orientation="Xyz", readout=0.002, time_offset=0.1))
    assert (r.orientation, r.readout, r.time_offset, r.video, r.camera) == ("Xyz", 0.002, 0.1, None, None)
    assert r.extra["orientation_source"] == "argument" and r.extra["gcsv_header"] == log.extra["gcsv_header"]
    raw = load_fwstab_log(write_fwstab_log(d / "raw.csv", imu))
    assert raw.camera is not None and raw.camera_readout == WALKSNAIL_READOUT_S and raw.readout is None
    # the Walksnail readout goes with the Walksnail camera: a lens of the user's brings its own (here none)
    lensed = load_recording(load_fwstab_log, raw.path, RecordingOptions(video=video, lens=LENS))
    assert lensed.readout == 0.0 and lensed.extra["camera_source"] == "intrinsics"


def test_csv_frame_times_must_count_the_videos_frames(rec):
    d, video, _, imu = rec
    p = d / "si.csv"
    np.savetxt(p, np.c_[imu.t, imu.gyro], delimiter=",", header="t,gx,gy,gz", comments="")
    frames = d / "frames.csv"
    frames.write_text("frame,t_start\n" + "".join(f"{k},{k / 30:.6f}\n" for k in range(20)))
    log = load_csv(p, frames=frames)
    assert log.frames_file == frames and len(log.frame_times) == 20
    with pytest.raises(InputError, match="20 frame times but the video has 30 frames") as e:
        load_recording(load_csv, p, RecordingOptions(video=video, lens=LENS), frames=frames)
    names_file(e, frames)


# --------------------------------------------------------------------------------------- bad input
def test_imu_not_covering_the_video(rec, caplog):
    d, video, _, _ = rec
    half = write_gcsv(d / "half.gcsv", synth_imu(0.0, 0.5), "XYZ", gscale=0.001)
    with pytest.raises(InputError, match=r"covers \[0\.000, 0\.49") as e:
        import_recording(load_gcsv, d / "c", RecordingOptions(video=video, lens=LENS), imu=half)
    names_file(e, half)
    assert not (d / "c").exists()
    assert "no offset within +-0.5 s makes it cover the video" in str(e.value)
    # a log whose clock starts 37 ms after the video's (what sync is for) imports, with a warning;
    # coverage is judged again after the sync
    late = write_gcsv(d / "late.gcsv", synth_imu(0.037, 1.1), "XYZ", gscale=0.001)
    import_recording(load_gcsv, d / "c", RecordingOptions(video=video, lens=LENS), imu=late)
    assert (d / "c" / "imu.csv").exists()
    warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert any("checked again once the sync has found the offset" in w for w in warned)


def test_missing_lens_video_and_files(rec):
    d, video, gcsv, _ = rec
    with pytest.raises(InputError, match="lens is needed") as e:
        import_recording(load_gcsv, d / "c", RecordingOptions(video=video), imu=gcsv)
    names_file(e, video)
    with pytest.raises(InputError, match="needs its video") as e:
        import_recording(load_gcsv, d / "c", RecordingOptions(lens=LENS), imu=gcsv)
    names_file(e, gcsv)
    with pytest.raises(InputError, match="not found") as e:
        import_recording(load_gcsv, d / "c", RecordingOptions(video=video, lens=LENS), imu=d / "nope.gcsv")
    names_file(e, d / "nope.gcsv")
    with pytest.raises(InputError, match="not found") as e:
        import_recording(load_gcsv, d / "c", RecordingOptions(video=d / "nope.mp4", lens=LENS), imu=gcsv)
    names_file(e, d / "nope.mp4")
    with pytest.raises(InputError, match="needs imu"):
        import_recording(load_gcsv, d / "c", RecordingOptions(video=video, lens=LENS), imu=None)
    with pytest.raises(InputError, match="unknown camera keys"):
        import_recording(load_gcsv, d / "c", RecordingOptions(video=video, lens={**LENS, "focal": 3}), imu=gcsv)


@pytest.mark.parametrize(
    "rows, match",
    [
        ("", "empty"),
        ("t,gx,gy,gz\n", "no samples"),
        ("t,gx,gy,gz\n0,1,2,3\n0.1,nan,2,3\n", "NaN"),
        ("t,gx,gy,gz\n0,1,2,3\n0.2,1,2,3\n0.1,1,2,3\n", "not increasing"),
        ("t,gx,gy,gz\n0,1,2,3\n0.1,1,2,3\n0.1,1,2,3\n", "duplicate"),
    ],
)
def test_bad_imu_rows_name_the_file(rec, rows, match):
    d, video, _, _ = rec
    p = d / "bad.csv"
    p.write_text(rows)
    with pytest.raises(InputError, match=match) as e:
        import_recording(load_csv, d / "c", RecordingOptions(video=video, lens=LENS), imu=p)
    names_file(e, p)


def test_unknown_orientation_names_the_file(rec):
    d, video, gcsv, imu = rec
    with pytest.raises(InputError, match="orientation") as e:
        import_recording(load_gcsv, d / "c", RecordingOptions(video=video, lens=LENS, orientation="XYY"), imu=gcsv)
    names_file(e, gcsv)
    p = write_fwstab_log(d / "raw.csv", imu)
    with pytest.raises(InputError, match="orientation") as e:
        import_recording(load_fwstab_log, d / "c", RecordingOptions(video=video, orientation="abc"), imu=p)
    names_file(e, p)


def test_existing_output_needs_overwrite(rec):
    d, video, gcsv, _ = rec
    out = import_recording(load_gcsv, d / "c", RecordingOptions(video=video, lens=LENS), imu=gcsv)
    with pytest.raises(InputError, match="exists") as e:
        import_recording(load_gcsv, out, RecordingOptions(video=video, lens=LENS), imu=gcsv)
    names_file(e, out)
    import_recording(load_gcsv, out, RecordingOptions(video=video, lens=LENS), imu=gcsv, overwrite=True, category="pan")
    assert Clip.load(out).meta.category == "pan"


# --------------------------------------------------------------------------------------- Hydra app
def _compose(overrides: list[str]):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        return compose("import", overrides=overrides)


@pytest.mark.parametrize("fmt", sorted(LOADERS))
def test_every_format_config_instantiates(fmt):
    cfg = _compose([f"import_format={fmt}", "out=x"])
    fn = instantiate(cfg.import_format)
    assert isinstance(fn, functools.partial) and fn.func is LOADERS[fmt]


def test_config_typos_are_refused():
    with pytest.raises(ConfigCompositionException):
        _compose(["lense=x.json"])
    with pytest.raises(ConfigCompositionException):
        _compose(["import_format=csv", "import_format.gyro_units=deg/s"])
    with pytest.raises(ConfigCompositionException):
        _compose(["import_format=gopro"])


def test_run_import_in_process(rec):
    d, video, gcsv, _ = rec
    cfg = _compose(
        [
            "import_format=gcsv",
            f"imu={gcsv}",
            f"video={video}",
            f"out={d / 'app'}",
            "lens={model: pinhole, fx: 50, fy: 50, cx: 31.5, cy: 17.5}",
            "category=roll",
        ]
    )
    out = import_app.run_import(cfg)
    meta = yaml.safe_load((out / "meta.yaml").read_text())
    assert meta["category"] == "roll" and meta["camera"]["fx"] == 50.0
    with pytest.raises(InputError, match="out="):
        import_app.run_import(_compose([f"imu={gcsv}"]))


@pytest.mark.parametrize("module", [["fwstab.apps.import_recording"], ["fwstab", "import"]])  # the app, the command
def test_cli_error_is_one_line(rec, module):
    d, video, gcsv, _ = rec
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            *module,
            "import_format=gcsv",
            f"imu={gcsv}",
            f"video={video}",
            f"out={d / 'cli'}",
            f"hydra.run.dir={d / 'h'}",
        ],
        capture_output=True,
        text=True,
        cwd=d,
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith(f"error: {video}: a lens is needed")
    assert not (d / "cli").exists()

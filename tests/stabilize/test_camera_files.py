"""Real recordings in one command: the IMU orientation found by the sync search when nobody gives
it, in-camera-stabilized video refused (by its motion, and by its metadata), a log missing a few frames at an
end bridged (more: an error saying which offset would cover it), and a camera file's own motion data."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from omegaconf import OmegaConf

from _shared import SHARED
from fwstab.apps.hydra_app import compose_config
from fwstab.data.clip import read_imu_csv, write_imu_csv
from fwstab.errors import InputError
from fwstab.methods import build_method
from fwstab.stabilize import stabilize_source
from fwstab.stabilize.options import StabilizeOptions
from fwstab.synth.generate import ClipSpec, VideoConfig

W, H, FPS, N = 320, 180, 30.0, 60
PLAIN3D = {"_target_": "fwstab.smoothing.plain3d.Plain3D"}


@pytest.fixture(scope="module")
def clip(synthetic_clip) -> Path:
    spec = ClipSpec(
        "open_space", 11, VideoConfig(width=W, height=H, fps=FPS, duration_s=N / FPS), imu_orientation="yXZ"
    )
    return synthetic_clip(spec)


def _lens(clip: Path) -> dict:
    c = yaml.safe_load((clip / "meta.yaml").read_text())["camera"]
    return {k: c[k] for k in ("model", "fx", "fy", "cx", "cy", "dist")}


def _opts(**kw) -> StabilizeOptions:
    return StabilizeOptions(path_plot=False, overwrite=True, **kw)


def test_unknown_orientation_is_found_by_the_sync_search(clip, tmp_path, capsys):
    imu = tmp_path / "gyro.csv"  # a plain csv says nothing about its axes
    shutil.copy2(clip / "imu.csv", imu)
    opts = _opts(imu=str(imu), lens=_lens(clip))
    res = stabilize_source(clip / "video.mp4", build_method(PLAIN3D), tmp_path / "o.mp4", opts)
    chosen = [n for n in res.notes if n.startswith("IMU orientation")]
    assert chosen and chosen[0].startswith("IMU orientation yXZ chosen by the sync search"), res.notes
    assert res.frames == (0, N)
    # told explicitly, no search runs
    res = stabilize_source(
        clip / "video.mp4",
        build_method(PLAIN3D),
        tmp_path / "o.mp4",
        _opts(imu=str(imu), lens=_lens(clip), orientation="yXZ"),
    )
    assert not [n for n in res.notes if n.startswith("IMU orientation")]


def test_no_clear_orientation_is_refused(clip, tmp_path):
    imu = tmp_path / "still.csv"  # a gyro that never turns: every orientation fits the same
    d = read_imu_csv(clip / "imu.csv")
    write_imu_csv(imu, type(d)(d.t, np.zeros_like(d.gyro) + 1e-4, d.accel))
    with pytest.raises(InputError, match="orientation is unknown and the sync search cannot tell it"):
        stabilize_source(
            clip / "video.mp4", build_method(PLAIN3D), tmp_path / "o.mp4", _opts(imu=str(imu), lens=_lens(clip))
        )
    assert not (tmp_path / "o.mp4").exists()


def test_in_camera_stabilized_video_is_refused(clip, tmp_path):
    # the EIS look-alike: the clip's own video stabilized (virtual camera held still), with the shaky gyro
    eis = Path(shutil.copytree(clip, tmp_path / "eis"))
    fixed = {"_target_": "fwstab.smoothing.fixed.Fixed"}
    stabilize_source(clip, build_method(fixed), tmp_path / "held.mp4", _opts(time_offset=None))
    shutil.copy2(tmp_path / "held.mp4", eis / "video.mp4")
    with pytest.raises(InputError, match="looks stabilized in the camera"):
        stabilize_source(eis, build_method(PLAIN3D), tmp_path / "o.mp4", _opts())
    res = stabilize_source(eis, build_method(PLAIN3D), tmp_path / "o.mp4", _opts(allow_eis=True))
    assert res.frames == (0, N)
    # the original clip passes the same check
    assert stabilize_source(clip, build_method(PLAIN3D), tmp_path / "p.mp4", _opts()).frames == (0, N)


def test_metadata_saying_eis_on_is_refused(clip, tmp_path):
    c = Path(shutil.copytree(clip, tmp_path / "c"))
    m = yaml.safe_load((c / "meta.yaml").read_text())
    m["import"] = {"in_camera_stabilization": "HS Boost"}
    (c / "meta.yaml").write_text(yaml.safe_dump(m))
    with pytest.raises(InputError, match=r"metadata says in-camera stabilization was on \(HS Boost\)"):
        stabilize_source(c, build_method(PLAIN3D), tmp_path / "o.mp4", _opts(time_offset=0.0))
    assert stabilize_source(c, build_method(PLAIN3D), tmp_path / "o.mp4", _opts(time_offset=0.0, allow_eis=True))


@pytest.mark.parametrize("missing", [2, 10])
def test_a_log_missing_frames_at_the_end(clip, tmp_path, missing):
    c = Path(shutil.copytree(clip, tmp_path / "c"))
    d = read_imu_csv(c / "imu.csv")
    t_cut = (N - missing) / FPS - 0.002  # the IMU clock = the video's at time_offset 0
    keep = d.t < t_cut
    write_imu_csv(c / "imu.csv", type(d)(d.t[keep], d.gyro[keep], None if d.accel is None else d.accel[keep]))
    opts = _opts(time_offset=0.0)
    if missing <= 3:
        res = stabilize_source(c, build_method(PLAIN3D), tmp_path / "o.mp4", opts)
        assert res.frames == (0, N)
        note = [n for n in res.notes if "misses frame(s)" in n]
        assert note and f"{N - 2}, {N - 1}" in note[0] and "edge orientation is held" in note[0]
    else:
        with pytest.raises(InputError, match=r"s shorter than the video|time_offset in \[") as e:
            stabilize_source(c, build_method(PLAIN3D), tmp_path / "o.mp4", opts)
        assert "allow_partial=true" in str(e.value)


def test_the_import_chooses_an_unknown_orientation(clip, tmp_path, caplog):
    from fwstab.apps.hydra_app import compose_config
    from fwstab.apps.import_recording import run_import

    lens = "{" + ", ".join(f"{k}: {v}" for k, v in _lens(clip).items()) + "}"
    cfg = compose_config(
        "import",
        [
            "import_format=csv",
            f"imu={clip / 'imu.csv'}",
            f"video={clip / 'video.mp4'}",
            f"lens={lens}",
            f"out={tmp_path / 'c'}",
        ],
    )
    run_import(cfg)
    meta = yaml.safe_load((tmp_path / "c" / "meta.yaml").read_text())
    assert meta["imu_orientation"] == "yXZ"
    assert meta["import"]["orientation_source"].startswith("IMU orientation yXZ chosen by the sync search")
    assert any("chosen by the sync search" in r.getMessage() for r in caplog.records)


def test_an_import_that_did_not_know_the_orientation_is_searched_at_stabilize(clip, tmp_path, capsys):
    from fwstab.data.importers import RecordingOptions, import_recording, load_csv

    out = tmp_path / "imported"  # the library call without the app's orientation_search: XYZ recorded
    import_recording(load_csv, out, RecordingOptions(video=clip / "video.mp4", lens=_lens(clip)), imu=clip / "imu.csv")
    imp = yaml.safe_load((out / "meta.yaml").read_text())["import"]
    assert imp["orientation_source"].startswith("default") and imp["readout_source"].startswith("unknown")
    res = stabilize_source(out, build_method(PLAIN3D), tmp_path / "o.mp4", _opts())
    assert any(n.startswith("IMU orientation yXZ chosen by the sync search") for n in res.notes), res.notes
    assert any(n.startswith("readout unknown") for n in res.notes), res.notes


KARMA = SHARED / "data" / "real" / "gopro-karma" / "karma.mp4"
needs_karma = pytest.mark.skipif(not KARMA.exists(), reason=f"{KARMA} is absent (the ../shared folder)")
KARMA_LENS = "GoPro/GoPro_HERO5 Black__Medium_2.7k_16by9_2704x1520-23.98fps.json"


@needs_karma
def test_one_command_from_a_gopro_file(tmp_path, caplog):
    """IMU, orientation, lens and settings from the file itself (GPMF via telemetry-parser); the lens is a match
    of the file's metadata (HERO5 Black, lens setting Medium = VFOV M, EIS off = EISA N), stated as
    information with its runner-up, not a warning."""
    opts = _opts(output_size=(426, 240), sync_window_s=3.0)
    with caplog.at_level(logging.INFO, logger="fwstab.data.importers.lens"):
        res = stabilize_source(KARMA, build_method(PLAIN3D), tmp_path / "k.mp4", opts)
    chosen = [r.getMessage() for r in caplog.records if "lens=auto: " in r.getMessage()]
    assert len(chosen) == 1 and f"({KARMA_LENS}) for the GoPro HERO5 Black: lens setting Medium" in chosen[0]
    assert "runner-up: GoPro HERO5 Black Medium 2704x1520 @59.94fps" in chosen[0]
    assert not [n for n in res.notes if "lens" in n and "readout" not in n], res.notes  # no lens warning
    assert res.frames[1] - res.frames[0] >= 360 and (tmp_path / "k.mp4").stat().st_size > 10_000


@needs_karma
def test_the_gopro_file_gets_an_eis_off_profile_that_needs_no_zoom(tmp_path):
    """karma.mp4 (a HERO5 Black on the Karma gimbal, EIS off): lens=auto's profile is a Medium calibration not
    made with EIS on, and the app's default method needs almost no zoom with it (the EIS-Y Medium profile, its
    principal point 13 % off-centre, needed a mean of 1.33). Takes ~10 s (426x240 output, whole clip)."""
    from fwstab.data.source import load_source
    from fwstab.io import lens_db
    from fwstab.io.lens_profile import lens_profile_from_dict

    src = load_source(KARMA)
    prof = next(e for e in lens_db.load_index()["profiles"] if e["file"] == KARMA_LENS)
    assert not lens_db.says_stabilized(" ".join(str(prof.get(k) or "") for k in ("note", "name", "file")))
    assert src.camera == lens_profile_from_dict(prof).camera.scaled(854, 480)
    method = build_method(OmegaConf.to_container(compose_config("stabilize", ["input=x", "out=y"]).method))
    res = stabilize_source(src, method, tmp_path / "k.mp4", _opts(output_size=(426, 240)))
    assert float(res.zoom.mean()) <= 1.05, float(res.zoom.mean())


def test_the_phone_clip_in_one_command(tmp_path):
    """A phone video, its gyro log and its frame times (on the log's clock, ~4.3e6 s from the container's):
    ``input= imu= frames= lens=`` stabilizes it; the orientation is the phone's landscape axes and the offset the
    one its sync finds (+21 ms at readout 0; the readout unknown, the joint fit's broad best ~18 ms moves it to
    ~+29 ms, the same mid-row timing)."""
    from _shared import shared_dir
    from fwstab.apps.stabilize import method_and_options
    from fwstab.stabilize.api import stabilize_source

    phone = shared_dir("data", "real", "phone-lhaippp")
    method, opts = method_and_options(
        [
            f"imu={phone / 'gyro.csv'}",
            f"frames={phone / 'frames.csv'}",
            "lens={model: pinhole, fx: 573.85, fy: 575.04, cx: 406.01, cy: 309.01}",
            "path_plot=false",
        ]
    )
    res = stabilize_source(phone / "video.mp4", method, tmp_path / "p.mp4", opts)
    assert res.stats.frames == 103 and res.zoom.max() < 1.3
    sync = next(n for n in res.notes if n.startswith("sync: IMU offset"))
    assert 15.0 < float(sync.split("offset ")[1].split(" ms")[0]) < 35.0, sync
    assert any(n.startswith("readout unknown; the fit is broad") for n in res.notes), res.notes
    assert any("IMU orientation yxz chosen by the sync search" in n for n in res.notes), res.notes

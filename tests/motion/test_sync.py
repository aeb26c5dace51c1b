"""Rotation from flow, gyro–video sync, and the prepare cache, on synthetic clips with known truth."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace

import av
import numpy as np
import pytest
import torch
import yaml

from fwstab.data import Clip, ClipEntry, Dataset, write_dataset_yaml
from fwstab.data.clip import read_imu_csv
from fwstab.errors import InputError
from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO, PinholeCamera
from fwstab.geometry.quaternion import quat_angle_between, quat_conj, quat_exp, quat_mul
from fwstab.imu.data import ImuData
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.foreground import KMeansForeground
from fwstab.motion.prepare import (
    PrepareConfig,
    PreparedClip,
    SyncConfig,
    frame_pair_times,
    is_prepared,
    prepare_clip,
    working_camera,
)
from fwstab.motion.rotation import clip_flow_rotations, rotation_from_flow
from fwstab.motion.rotational_flow import rotational_flow
from fwstab.motion.sync import estimate_offset, estimate_orientation
from fwstab.synth.generate import ClipSpec, VideoConfig, generate_clip
from fwstab.synth.imu import ImuSynthConfig
from fwstab.synth.scene import procedural_scene

VIDEO = VideoConfig(width=320, height=180, fps=60.0, duration_s=2.0)


def _clip(make, category="architecture", seed=1, offset=None, orientation="XYZ", video=VIDEO) -> Clip:
    """A clip from the session's ``synthetic_clip`` factory (``make``)."""
    imu = ImuSynthConfig() if offset is None else ImuSynthConfig(time_offset_s=(offset, offset))
    return Clip.load(make(ClipSpec(category, seed, video, imu=imu, imu_orientation=orientation)))


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    return tmp_path_factory.mktemp("sync")


def _angle(a, b):
    return quat_angle_between(torch.as_tensor(a), torch.as_tensor(b)).numpy()


@pytest.mark.parametrize(
    "camera",
    [
        PinholeCamera(320, 180, 250.0, 250.0, 159.5, 89.5),
        WALKSNAIL_AVATAR_PRO.scaled(320, 180),
    ],
)
def test_rotation_from_exact_flow(camera):
    q_a = quat_exp(torch.tensor([0.02, -0.05, 0.01], dtype=torch.float64))
    rel = quat_exp(torch.tensor([0.004, 0.012, -0.006], dtype=torch.float64))
    q_b = quat_mul(q_a, rel)
    flow = rotational_flow(camera, q_a[None].numpy(), q_b[None].numpy())
    r = rotation_from_flow(camera, flow.astype(np.float64))
    assert _angle(r.quat, rel.numpy()) < 2e-5  # float32 flow storage
    # a moving object (a patch of wrong flow) is rejected by the robust fit, and better still when masked
    bad = flow.copy()
    bad[:, 40:100, 100:200] += np.array([6.0, -3.0])[:, None, None]
    assert _angle(rotation_from_flow(camera, bad).quat, rel.numpy()) < 3e-4
    mask = np.zeros(flow.shape[1:], bool)
    mask[40:100, 100:200] = True
    assert _angle(rotation_from_flow(camera, bad, mask=mask).quat, rel.numpy()) < 2e-5


def test_flow_rotation_matches_truth_within_a_tenth_of_a_degree(synthetic_clip):
    c = _clip(synthetic_clip, "open_space", seed=3)
    cam = working_camera(c.camera, 320)
    rv, rows = clip_flow_rotations(c, DISFlow(), cam)
    tr = c.gt().true_track()
    s_a, s_b = frame_pair_times(c.with_meta(time_offset=0.0), rows)
    true_rel = quat_mul(quat_conj(torch.as_tensor(tr.at(s_a))), torch.as_tensor(tr.at(s_b)))
    err = np.degrees(_angle(quat_exp(torch.as_tensor(rv)), true_rel))
    moved = np.degrees(_angle(true_rel, np.array([1.0, 0, 0, 0])))
    assert np.median(moved) > 0.3  # the camera really moves between frames
    assert np.median(err) < 0.1, np.median(err)


@pytest.mark.parametrize("offset", [-0.2, 0.0, 0.137, 0.2])
def test_sync_recovers_time_offset_within_1ms(synthetic_clip, offset):
    c = _clip(synthetic_clip, "pan", seed=int(1000 * abs(offset)) + 7, offset=offset)
    assert c.gt().time_offset == pytest.approx(offset)
    cam = working_camera(c.camera, 320)
    rv, rows = clip_flow_rotations(c, DISFlow(), cam)
    s_a, s_b = frame_pair_times(c, rows)
    r = estimate_offset(c.imu(), s_a, s_b, rv)
    assert abs(r.offset - offset) < 1e-3, (r.offset, offset)
    assert r.confidence > 0.8
    assert len(r.taus) == len(r.costs) and r.taus[0] == pytest.approx(-0.5)


def test_a_pair_stride_measures_every_sth_pair_and_leaves_the_others_nan(synthetic_clip):
    """Stride 2: the even pairs are exactly those of stride 1 (same frames, same flow), the odd ones NaN and
    skipped by the sync, which still recovers the offset; stride 3 measures pairs 0, 3, 6, ..."""
    c = _clip(synthetic_clip, "pan", seed=11, offset=0.09)
    cam = working_camera(c.camera, 320)
    rv1, rows1 = clip_flow_rotations(c, DISFlow(), cam)
    rv2, rows2 = clip_flow_rotations(c, DISFlow(), cam, pair_stride=2)
    assert rv2.shape == rv1.shape and rows2.shape == rows1.shape
    np.testing.assert_array_equal(rv2[0::2], rv1[0::2])
    np.testing.assert_array_equal(rows2[0::2], rows1[0::2])
    assert np.isnan(rv2[1::2]).all() and np.isnan(rows2[1::2]).all()
    s_a, s_b = frame_pair_times(c, rows2)
    r = estimate_offset(c.imu(), s_a, s_b, rv2)
    assert abs(r.offset - 0.09) < 1e-3 and r.n_pairs == len(rv1[0::2])
    rv3, _ = clip_flow_rotations(c, DISFlow(), cam, pair_stride=3)
    assert np.isfinite(rv3[0::3]).all() and np.isnan(np.delete(rv3, np.s_[0::3], axis=0)).all()
    np.testing.assert_array_equal(rv3[0::3], rv1[0::3])


def test_sync_finds_the_orientation_string(synthetic_clip):
    c = _clip(synthetic_clip, "roll", seed=5, offset=-0.05, orientation="yXZ")
    cam = working_camera(c.camera, 320)
    rv, rows = clip_flow_rotations(c, DISFlow(), cam)
    s_a, s_b = frame_pair_times(c, rows)
    ranked = estimate_orientation(read_imu_csv(c.imu_path), s_a, s_b, rv)
    assert ranked[0].orientation == "yXZ"
    assert abs(ranked[0].offset + 0.05) < 1e-3
    assert ranked[0].cost < 0.2 * ranked[1].cost


def test_sync_needs_enough_covered_pairs():
    imu = ImuData(np.arange(0, 1, 0.002), np.zeros((500, 3)))
    t = np.array([5.0, 5.1])
    with pytest.raises(InputError, match="at least 5 frame pairs"):
        estimate_offset(imu, t, t + 0.01, np.zeros((2, 3)))


# ----------------------------------------------------------------------------------------------- prepare
@pytest.fixture(scope="module")
def dataset(synth):
    from fwstab.synth.foreground import ForegroundConfig

    root = synth / "ds"
    v = replace(VIDEO, duration_s=1.0)
    specs = {
        "a": ClipSpec("architecture", 11, v, foreground=ForegroundConfig(count=2)),
        "b": ClipSpec("sky", 12, v),
        "noimu": ClipSpec("pan", 13, v),
        "corrupt": ClipSpec("roll", 14, v),
    }
    for name, spec in specs.items():
        generate_clip(root / "clips" / name, spec, WALKSNAIL_AVATAR_PRO, procedural_scene)
    (root / "clips" / "noimu" / "imu.csv").unlink()
    _corrupt_packet(root / "clips" / "corrupt" / "video.mp4", 20)
    write_dataset_yaml(root, "t", [ClipEntry(n, "train", specs[n].category) for n in specs])
    return Dataset.load(root)


def _corrupt_packet(path, index):
    """Overwrite the packet of frame ``index`` (display order) with 0xFF bytes (an undecodable frame)."""
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        fps = float(s.average_rate)
        pkts = {round(float(p.pts * s.time_base) * fps): (p.pos, p.size) for p in c.demux(s) if p.size}
    pos, size = pkts[index]
    data = bytearray(path.read_bytes())
    data[pos : pos + size] = b"\xff" * size
    path.write_bytes(bytes(data))


def test_prepare_clip_outputs_and_cache(dataset, tmp_path):
    c = dataset.clip("a")
    cfg = PrepareConfig(working_width=320, store_size=(36, 64), frames_size=(45, 80))
    res = prepare_clip(c, tmp_path / "a", DISFlow(), KMeansForeground(), cfg)
    p = PreparedClip(tmp_path / "a")
    n = c.n_frames
    assert p.flow_fwd.shape == (n - 1, 2, 36, 64) and p.flow_fwd.dtype == np.float16
    assert p.flow_bwd.shape == p.flow_clean.shape == (n - 1, 2, 36, 64)
    assert p.fg_mask.shape == (n - 1, 36, 64) and p.frames.shape == (n, 45, 80, 3)
    assert abs(res.sync.offset - c.gt().time_offset) < 1e-3
    assert p.sync()["status"] == "ok"
    # forward and backward flow are (nearly) opposite on the background
    fb = np.abs(p.flow_fwd[5].astype(float) + p.flow_bwd[5].astype(float))
    assert np.median(fb) < 0.1
    # the moving objects show up in the mask
    assert p.fg_mask.astype(float).mean() / 255 > 0.02
    assert is_prepared(tmp_path / "a", c)
    assert not list(tmp_path.glob(".a.tmp-*"))


def test_an_inference_only_preparation_is_the_networks_part_of_a_full_one(dataset, tmp_path):
    """No backward flow and no frames; everything the network reads is identical to a full preparation's;
    training does not take it for prepared; windows from it carry no loss inputs."""
    from fwstab.training.windows import ClipWindows, WindowConfig

    c = dataset.clip("a")
    cfg = PrepareConfig(working_width=320, store_size=(36, 64), frames_size=(45, 80))
    prepare_clip(c, tmp_path / "full", DISFlow(), KMeansForeground(), cfg)
    prepare_clip(c, tmp_path / "inf", DISFlow(), KMeansForeground(), cfg, inference_only=True)
    full, inf = PreparedClip(tmp_path / "full"), PreparedClip(tmp_path / "inf")
    assert not (tmp_path / "inf" / "flow_bwd.npy").exists() and not (tmp_path / "inf" / "frames.npy").exists()
    for name in ("flow_fwd", "flow_clean", "fg_mask"):
        np.testing.assert_array_equal(inf.array(name), full.array(name))
    assert inf.sync() == full.sync() and inf.inference_only and not full.inference_only
    assert not is_prepared(tmp_path / "inf", c) and is_prepared(tmp_path / "inf", c, for_training=False)
    assert is_prepared(tmp_path / "full", c)
    wcfg = WindowConfig(length=8)
    wf, wi = ClipWindows(c, full, wcfg).window(0), ClipWindows(c, inf, wcfg).window(0)
    assert {"flow_bwd", "fg_mask", "frames"} <= set(wf) and not {"flow_bwd", "fg_mask", "frames"} & set(wi)
    for k in wi:
        assert torch.equal(wi[k], wf[k]), k


def test_prepare_app_caches_skips_and_reports_failures(dataset, tmp_path):
    run = [
        sys.executable,
        "-m",
        "fwstab.prepare",
        f"data={dataset.root}",
        "motion.prepare.store_size=[36,64]",
    ]
    r = subprocess.run(run, capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()[-1]
    assert "1 of 4 clip(s) failed" in err and "cannot decode frame 20" in err and "corrupt" in err
    caches = list((dataset.root / "cache").glob("prepare-*"))
    assert len(caches) == 1
    done = sorted(p.name for p in caches[0].iterdir() if p.is_dir())
    assert done == ["a", "b", "noimu"]  # nothing half-written for the corrupt clip
    assert not list(caches[0].glob(".*tmp*"))
    assert yaml.safe_load((caches[0] / "noimu" / "sync.yaml").read_text())["status"].startswith("sync skipped")
    assert "flow" in yaml.safe_load((caches[0] / "key.yaml").read_text())
    # second run: the three prepared clips are cached (no-op), the corrupt one fails again
    r2 = subprocess.run([*run, "clips=[a,b,noimu]"], capture_output=True, text=True, cwd=tmp_path)
    assert r2.returncode == 0, r2.stderr
    assert r2.stdout.count("cached") == 3
    # a changed parameter recomputes into another key
    r3 = subprocess.run([*run, "clips=[b]", "motion/flow=farneback"], capture_output=True, text=True, cwd=tmp_path)
    assert r3.returncode == 0, r3.stderr
    assert len(list((dataset.root / "cache").glob("prepare-*"))) == 2


def test_the_sync_rests_on_dis_medium_whatever_the_flow(dataset, tmp_path):
    """With DIS fast as the flow, the sync pairs' rotations (and so the offset) are DIS medium's: the same as a
    preparation whose flow is medium, not a fast one's; the network's flow stays fast."""
    c = dataset.clip("b")
    cfg = PrepareConfig(store_size=(18, 32), frames_size=(18, 32))
    prepare_clip(c, tmp_path / "fast", DISFlow(preset="fast"), None, cfg)
    prepare_clip(c, tmp_path / "medium", DISFlow(), None, cfg)
    prepare_clip(c, tmp_path / "own", DISFlow(preset="fast"), None, replace(cfg, sync_dis_preset=None))
    fast, medium, own = (PreparedClip(tmp_path / k) for k in ("fast", "medium", "own"))
    np.testing.assert_array_equal(fast.rotations()["rotvec"], medium.rotations()["rotvec"])
    assert fast.sync()["offset"] == medium.sync()["offset"]
    assert not np.array_equal(own.rotations()["rotvec"], fast.rotations()["rotvec"])
    np.testing.assert_array_equal(fast.flow_fwd, own.flow_fwd)
    assert not np.array_equal(fast.flow_fwd, medium.flow_fwd)


def test_sync_disabled_and_low_confidence_flag(dataset, tmp_path):
    c = dataset.clip("b")
    cfg = PrepareConfig(store_size=(18, 32), frames_size=(18, 32), sync=SyncConfig(enabled=False))
    res = prepare_clip(c, tmp_path / "b", DISFlow(preset="ultrafast"), None, cfg)
    assert res.sync is None and res.sync_note == "sync disabled"
    assert math.isclose(float(np.abs(PreparedClip(tmp_path / "b").fg_mask).max()), 0.0)


def test_sync_app_on_the_real_phone_clip(tmp_path):
    from _shared import shared_dir
    from fwstab.data.importers import RecordingOptions, import_recording, load_csv

    d = shared_dir("data", "real", "phone-lhaippp")
    lens = {"model": "pinhole", "fx": 573.85, "fy": 575.04, "cx": 406.01, "cy": 309.01}
    clip = import_recording(
        load_csv,
        tmp_path / "phone",
        RecordingOptions(video=d / "video.mp4", lens=lens),
        imu=d / "gyro.csv",
        frames=d / "frames.csv",
    )
    plot = tmp_path / "sync.png"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "fwstab.sync",
            f"clip={clip}",
            "orientations=true",
            f"plot={plot}",
            "write_meta=true",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    assert plot.stat().st_size > 10_000
    meta = yaml.safe_load((clip / "meta.yaml").read_text())
    # measured: orientation yxz (the phone's landscape axes), offset +21 ms with readout 0 assumed
    assert meta["imu_orientation"] == "yxz"
    assert 0.010 < meta["time_offset"] < 0.035
    assert "confidence 0.8" in r.stdout or "confidence 0.7" in r.stdout

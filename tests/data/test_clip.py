"""The clip layout (SPEC 3): write_clip + Clip.load round trip, errors, atomic outputs, dataset.yaml."""

from __future__ import annotations

import hashlib
import inspect
import os
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from fwstab.data import cache as layout
from fwstab.data.clip import (
    Clip,
    ClipMeta,
    read_frames_csv,
    read_meta,
    write_clip,
    write_frames_csv,
    write_meta,
)
from fwstab.data.dataset import ClipEntry, Dataset, write_dataset_yaml
from fwstab.errors import InputError
from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO, PinholeCamera
from fwstab.geometry.quaternion import quat_angle_between, quat_exp
from fwstab.imu.axes import apply_orientation
from fwstab.imu.data import ImuData
from fwstab.io.frames import FrameTimes
from fwstab.io.video import VideoWriter

W, H, N_FRAMES, FPS = 32, 24, 12, 30.0
GYRO_IMU = np.array([0.8, -0.3, 1.2])  # rad/s in IMU axes
OFFSET = 0.02  # t_video = t_imu + OFFSET


def frame_image(i: int) -> np.ndarray:
    img = np.full((H, W, 3), 40 + 15 * i, np.uint8)
    img[4:12, (2 * i) % 24 : (2 * i) % 24 + 8] = 230
    return img


def make_video(path: Path, n: int = N_FRAMES) -> Path:
    with VideoWriter(path, W, H, FPS) as w:
        for i in range(n):
            w.write(frame_image(i))
    return path


def make_inputs(tmp_path: Path) -> tuple[ClipMeta, ImuData, Path, FrameTimes]:
    src = make_video(tmp_path / "src" / "raw.mp4")
    t = np.arange(-0.1, 0.6, 0.002)  # 500 Hz, IMU clock
    rng = np.random.default_rng(0)
    accel = np.tile([0.1, -9.8, 0.3], (t.size, 1)) + rng.normal(0, 0.05, (t.size, 3))
    imu = ImuData(t, np.tile(GYRO_IMU, (t.size, 1)), accel)
    ft = FrameTimes(0.001 + np.arange(N_FRAMES) / FPS, np.full(N_FRAMES, 0.004), np.full(N_FRAMES, 0.005))
    meta = ClipMeta(
        camera=WALKSNAIL_AVATAR_PRO.scaled(W, H),
        readout=0.005,
        imu_orientation="yXZ",
        time_offset=OFFSET,
        fps=FPS,
        category="sky",
        source="unit test",
        licence="CC0",
        extra={"pilot": "nobody", "wingbeat_hz": 7.5},
    )
    return meta, imu, src, ft


@pytest.fixture
def clip_dir(tmp_path) -> tuple[Path, ClipMeta, ImuData, FrameTimes, Path]:
    meta, imu, src, ft = make_inputs(tmp_path)
    out = write_clip(tmp_path / "ds" / "clips" / "c001", meta, imu, video=src, frame_times=ft)
    return out, meta, imu, ft, src


def edit_meta(folder: Path, **changes) -> None:
    p = folder / "meta.yaml"
    d = yaml.safe_load(p.read_text())
    for k, v in changes.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = v
    p.write_text(yaml.safe_dump(d))


def no_tmp(folder: Path) -> list[str]:
    return sorted(p for p in os.listdir(folder) if ".tmp-" in p or ".old-" in p)


# --------------------------------------------------------------------------------- round trip
def test_write_clip_load_round_trip(clip_dir):
    out, meta, imu, ft, _ = clip_dir
    assert sorted(os.listdir(out)) == ["frames.csv", "imu.csv", "meta.yaml", "video.mp4"]
    clip = Clip.load(out)
    assert clip.id == "c001" and clip.dir == out
    # meta: every field, the camera (exact through YAML) and the extra keys
    assert clip.meta == meta
    assert clip.camera == meta.camera
    assert clip.meta.extra == {"pilot": "nobody", "wingbeat_hz": 7.5}
    # IMU: the file keeps IMU axes; Clip.imu() maps them to camera axes by the orientation string
    got = clip.imu()
    assert np.abs(got.t - imu.t).max() <= 5e-10
    assert np.abs(got.gyro - apply_orientation(imu.gyro, "yXZ")).max() <= 1e-8
    assert np.abs(got.accel - apply_orientation(imu.accel, "yXZ")).max() <= 1e-7
    assert got.gyro[0].tolist() == pytest.approx([0.3, 0.8, 1.2], abs=1e-12)
    # frame times, exposure, readout
    ft2 = clip.frame_times()
    assert np.abs(ft2.t_start - ft.t_start).max() <= 5e-10
    assert np.array_equal(ft2.exposure, ft.exposure) and np.array_equal(ft2.readout, ft.readout)
    assert clip.n_frames == N_FRAMES
    info = clip.video_info()
    assert (info.width, info.height, info.n_frames) == (W, H, N_FRAMES)
    assert clip.has_imu and not clip.has_gt


def test_frames_stream_one_at_a_time(clip_dir):
    clip = Clip.load(clip_dir[0])
    it = clip.frames()
    assert inspect.isgenerator(it)
    first = next(it)
    assert first.shape == (H, W, 3) and first.dtype == np.uint8
    assert np.abs(first.astype(int) - frame_image(0).astype(int)).mean() < 3
    rest = list(it)
    assert len(rest) == N_FRAMES - 1
    for i, img in enumerate(rest, start=1):
        assert np.abs(img.astype(int) - frame_image(i).astype(int)).mean() < 3, i
    part = list(clip.frames(fmt="gray", start=4, stop=6))
    assert len(part) == 2 and part[0].shape == (H, W)


def test_orientation_track_and_rows_use_orientation_and_offset(clip_dir):
    clip = Clip.load(clip_dir[0])
    w_cam = apply_orientation(GYRO_IMU, "yXZ")
    t0_video = -0.1 + OFFSET  # first IMU sample on the video clock
    track = clip.orientation_track()
    assert track.t[0] == pytest.approx(t0_video, abs=1e-9)
    q = clip.row_orientations()
    assert q.shape == (N_FRAMES, H, 4)
    ft = clip.frame_times()
    t_row = ft.t_start[:, None] + np.arange(H)[None] / H * 0.005
    ref = quat_exp(torch.as_tensor(w_cam * (t_row - t0_video)[..., None]))
    assert float(quat_angle_between(torch.as_tensor(q), ref).max()) < 1e-8
    assert clip.video_span() == pytest.approx((ft.t_start[0], ft.t_start[-1] + 0.005))


def test_frame_times_from_container_without_frames_csv(clip_dir):
    out = clip_dir[0]
    (out / "frames.csv").unlink()
    clip = Clip.load(out)
    ft = clip.frame_times()
    assert ft.exposure is None and ft.readout is None
    assert np.abs(ft.t_start - np.arange(N_FRAMES) / FPS).max() < 1e-6


def test_with_meta_and_no_imu(tmp_path):
    meta, _, src, _ = make_inputs(tmp_path)
    out = write_clip(tmp_path / "c", meta, None, video=src)
    clip = Clip.load(out)
    assert not clip.has_imu
    c2 = clip.with_meta(time_offset=0.5, imu_orientation="XYZ")
    assert c2.meta.time_offset == 0.5 and c2.meta.imu_orientation == "XYZ" and clip.meta.time_offset == OFFSET


def test_source_video_untouched(tmp_path):
    meta, imu, src, ft = make_inputs(tmp_path)
    before = hashlib.sha256(src.read_bytes()).hexdigest()
    mtime = src.stat().st_mtime_ns
    out = write_clip(tmp_path / "c", meta, imu, video=src, frame_times=ft)
    assert hashlib.sha256(src.read_bytes()).hexdigest() == before and src.stat().st_mtime_ns == mtime
    assert (out / "video.mp4").read_bytes() == src.read_bytes()


def test_meta_round_trip_pinhole_and_defaults(tmp_path):
    cam = PinholeCamera(W, H, 30.0, 31.0, 15.5, 11.5, (-0.1, 0.01, 0.0, 0.0, 0.0))
    meta = ClipMeta(camera=cam)
    write_meta(tmp_path / "meta.yaml", meta)
    back = read_meta(tmp_path / "meta.yaml")
    assert back == meta
    defaults = (back.readout, back.imu_orientation, back.time_offset, back.video)
    assert defaults == (0.0, "XYZ", 0.0, "video.mp4")


# --------------------------------------------------------------------------------- load errors
def test_load_missing_folder(tmp_path):
    p = tmp_path / "nope"
    with pytest.raises(InputError, match=f"^{p}: clip folder not found"):
        Clip.load(p)
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InputError, match="clip folder not found"):
        Clip.load(f)


def test_load_missing_meta(clip_dir):
    out = clip_dir[0]
    (out / "meta.yaml").unlink()
    with pytest.raises(InputError, match=f"^{out / 'meta.yaml'}: meta.yaml not found"):
        Clip.load(out)


def test_load_missing_video(clip_dir):
    out = clip_dir[0]
    (out / "video.mp4").unlink()
    with pytest.raises(InputError, match=f"^{out / 'video.mp4'}: video file not found"):
        Clip.load(out)
    edit_meta(out, video="other.mkv")
    with pytest.raises(InputError, match=r"other\.mkv: video file not found"):
        Clip.load(out)


@pytest.mark.parametrize("bad", ["XXY", "ABC", "XY", "yxzz"])
def test_load_unknown_orientation(clip_dir, bad):
    out = clip_dir[0]
    edit_meta(out, imu_orientation=bad)
    with pytest.raises(InputError, match=f"^{out / 'meta.yaml'}: unknown IMU orientation string '{bad}'"):
        Clip.load(out)


def test_load_camera_errors(clip_dir):
    out = clip_dir[0]
    p = out / "meta.yaml"
    cam = yaml.safe_load(p.read_text())["camera"]
    edit_meta(out, camera={**cam, "focal_mm": 2.1})
    with pytest.raises(InputError, match=f"^{p}: camera: unknown camera keys \\['focal_mm'\\]"):
        Clip.load(out)
    edit_meta(out, camera={**cam, "model": "equirect"})
    with pytest.raises(InputError, match="camera: unknown camera model 'equirect'"):
        Clip.load(out)
    edit_meta(out, camera={k: v for k, v in cam.items() if k != "fx"})
    with pytest.raises(InputError, match="camera is missing \\['fx'\\]"):
        Clip.load(out)
    edit_meta(out, camera=None)
    with pytest.raises(InputError, match=f"^{p}: meta has no 'camera'"):
        Clip.load(out)


def test_load_bad_yaml_and_values(clip_dir):
    out = clip_dir[0]
    p = out / "meta.yaml"
    good = p.read_text()
    p.write_text("camera: [1, 2\n")
    with pytest.raises(InputError, match=f"^{p}: invalid YAML"):
        Clip.load(out)
    p.write_text("- just\n- a list\n")
    with pytest.raises(InputError, match="must be a mapping"):
        Clip.load(out)
    p.write_text(good)
    edit_meta(out, readout=float("nan"))
    with pytest.raises(InputError, match="readout is not a finite number"):
        Clip.load(out)


def test_orientation_track_requires_imu_coverage(clip_dir):
    out = clip_dir[0]
    clip = Clip.load(out)
    clip.orientation_track()  # covers with the default offset
    late = clip.with_meta(time_offset=-0.3)  # IMU now ends before the last frame
    with pytest.raises(InputError, match=f"^{out / 'imu.csv'}: IMU log covers .* but the video needs"):
        late.orientation_track()
    with pytest.raises(InputError, match="IMU log covers"):
        Clip.load(out).orientation_track(time_offset=0.2)
    late.orientation_track(check_coverage=False)  # explicitly allowed


def test_imu_errors_surface_with_clip_path(clip_dir):
    out = clip_dir[0]
    (out / "imu.csv").write_text("t,gx,gy,gz\n0.0,0,0,0\n0.0,0,0,0\n")
    with pytest.raises(InputError, match=f"^{out / 'imu.csv'}: duplicate IMU timestamp 0.0"):
        Clip.load(out).imu()


# --------------------------------------------------------------------------------- frames.csv
BAD_FRAMES = {
    "empty": ("", "frames.csv is empty"),
    "header only": ("frame,t_start\n", "frames.csv is empty"),
    "missing column": ("frame,time\n0,0.0\n", "needs columns frame,t_start"),
    "gap": ("frame,t_start\n0,0.0\n2,0.1\n", "without gaps"),
    "not increasing": ("frame,t_start\n0,0.0\n1,0.1\n2,0.1\n", "not increasing at frame 2"),
    "nan": ("frame,t_start\n0,0.0\n1,nan\n", "NaN"),
    "text": ("frame,t_start\n0,zero\n", "unparsable row"),
    "short row": ("frame,t_start,exposure\n0,0.0\n", "unparsable row"),
}


@pytest.mark.parametrize("case", list(BAD_FRAMES))
def test_frames_csv_errors(tmp_path, case):
    text, problem = BAD_FRAMES[case]
    p = tmp_path / "frames.csv"
    p.write_text(text)
    with pytest.raises(InputError) as ei:
        read_frames_csv(p)
    assert str(ei.value).startswith(f"{p}: ") and problem in str(ei.value)


def test_frames_csv_missing_and_round_trip(tmp_path):
    with pytest.raises(InputError, match=r"frames\.csv not found"):
        read_frames_csv(tmp_path / "frames.csv")
    ft = FrameTimes(np.array([0.0, 1 / 60, 2 / 60]))
    write_frames_csv(tmp_path / "frames.csv", ft)
    assert (tmp_path / "frames.csv").read_text().splitlines()[0] == "frame,t_start"
    back = read_frames_csv(tmp_path / "frames.csv")
    assert np.abs(back.t_start - ft.t_start).max() <= 5e-10 and back.exposure is None


# ------------------------------------------------------------------------------ atomic writes
def test_write_clip_exception_leaves_nothing(tmp_path, monkeypatch):
    meta, imu, src, ft = make_inputs(tmp_path)
    parent = tmp_path / "ds" / "clips"
    target = parent / "c"

    import fwstab.data.clip as clip_mod

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(clip_mod, "write_meta", boom)  # fails after video, imu and frames were written
    with pytest.raises(RuntimeError, match="disk full"):
        write_clip(target, meta, imu, video=src, frame_times=ft)
    assert not target.exists()
    assert os.listdir(parent) == []


def test_write_clip_missing_video_leaves_nothing(tmp_path):
    meta, imu, _, _ = make_inputs(tmp_path)
    target = tmp_path / "out" / "c"
    with pytest.raises(InputError, match=r"nope\.mp4: video file not found"):
        write_clip(target, meta, imu, video=tmp_path / "nope.mp4")
    assert os.listdir(tmp_path / "out") == []


def test_write_clip_refuses_existing_unless_overwrite(clip_dir, tmp_path):
    out, meta, imu, ft, src = clip_dir
    before = (out / "meta.yaml").read_text()
    with pytest.raises(InputError, match=f"^{out}: output folder exists"):
        write_clip(out, meta, imu, video=src, frame_times=ft)
    assert (out / "meta.yaml").read_text() == before
    (out / "notes.txt").write_text("the user's")  # a file the clip writer did not write keeps the folder
    pan = meta.__class__(**{**meta.__dict__, "category": "pan"})
    with pytest.raises(InputError, match="holds files this step did not write"):
        write_clip(out, pan, imu, video=src, overwrite=True)
    assert (out / "notes.txt").read_text() == "the user's" and (out / "meta.yaml").read_text() == before
    (out / "notes.txt").unlink()
    write_clip(out, pan, imu, video=src, overwrite=True)
    assert Clip.load(out).meta.category == "pan"
    assert not (out / "frames.csv").exists()
    assert no_tmp(out.parent) == []


# ------------------------------------------------------------------------------- dataset.yaml
def test_dataset_round_trip_and_errors(clip_dir):
    out = clip_dir[0]
    root = out.parent.parent
    (root / "clips" / "c002").mkdir()
    write_dataset_yaml(
        root,
        "unit",
        [ClipEntry("c001", "test", "sky"), ClipEntry("c002", "train", "pan")],
        source="synthetic",
        licence="CC0",
    )
    ds = Dataset.load(root)
    assert ds.name == "unit" and ds.info == {"source": "synthetic", "licence": "CC0"}
    assert ds.ids() == ["c001", "c002"] and ds.ids("test") == ["c001"] and ds.ids("val") == []
    assert ds.clip("c001").meta.category == "sky"
    assert [c.id for c in ds.clips("test")] == ["c001"]
    assert ds.cache_dir == root / "cache"
    p = root / "dataset.yaml"
    p.write_text("name: x\nclips:\n  - {id: c001, split: holdout}\n")
    with pytest.raises(InputError, match="unknown split 'holdout'"):
        Dataset.load(root)
    p.write_text("name: x\nclips:\n  - {id: c009}\n")
    with pytest.raises(InputError, match=r"c009: clip listed in dataset\.yaml is missing"):
        Dataset.load(root)
    p.write_text("- a\n- b\n")
    with pytest.raises(InputError, match=f"^{p}: dataset.yaml must be a mapping"):
        Dataset.load(root)
    p.unlink()
    with pytest.raises(InputError, match=r"dataset\.yaml not found"):
        Dataset.load(root)


def test_dataset_layout_in_one_place(tmp_path):
    root = tmp_path / "ds"
    assert layout.dataset_file(root) == root / "dataset.yaml"
    assert layout.clip_dir(root, "c1") == root / "clips" / "c1" and layout.clips_dir(root) == root / "clips"
    prep = layout.prepared_dir(root, "abc123")
    assert prep == root / "cache" / "prepare-abc123" and layout.prepared_clip_dir(prep, "c1") == prep / "c1"
    assert layout.dataset_root_of(layout.clip_dir(root, "c1")) == root
    assert layout.dataset_root_of(tmp_path / "single" / "c1") is None  # a clip outside a dataset
    assert layout.prepared_files(layout.clip_dir(root, "c1"), "sync.yaml") == []
    for key in ("k2", "k1"):
        (layout.prepared_dir(root, key) / "c1").mkdir(parents=True)
        (layout.prepared_dir(root, key) / "c1" / "sync.yaml").write_text("offset: 0.0\n")
    (layout.prepared_dir(root, "k1") / "c2").mkdir()
    found = layout.prepared_files(layout.clip_dir(root, "c1"), "sync.yaml")
    assert found == [layout.prepared_dir(root, k) / "c1" / "sync.yaml" for k in ("k1", "k2")]
    assert layout.prepared_files(tmp_path / "single" / "c1", "sync.yaml") == []


def test_ground_truth(clip_dir):
    out = clip_dir[0]
    (out / "gt").mkdir()
    t = np.linspace(0, 0.5, 51)
    q = quat_exp(torch.as_tensor(np.outer(t, [0.0, 1.0, 0.0]))).numpy()
    np.savez(out / "gt" / "trajectory.npz", t=t, q_true=q, q_intended=q, time_offset=OFFSET)
    clip = Clip.load(out)
    assert clip.has_gt
    gt = clip.gt()
    assert gt.time_offset == OFFSET and gt.masks_dir is None and gt.mask(0) is None
    ref = quat_exp(torch.tensor([0.0, 0.25, 0.0], dtype=torch.float64)).numpy()
    assert np.abs(gt.true_track().at(0.25) - ref).max() < 1e-12
    (out / "gt" / "trajectory.npz").unlink()
    with pytest.raises(InputError, match="clip has no ground truth"):
        clip.gt()

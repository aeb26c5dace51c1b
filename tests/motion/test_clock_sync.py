"""The whole-flight sync end to end on synthetic clips with clock faults (drift, steps): the offset at every
frame against the exact truth; ``sync=auto`` in stabilize and ``fwstab sync``; on clean clips the same offset
as the single-window sync."""

from __future__ import annotations

import math
import re
import shutil
from dataclasses import replace

import numpy as np
import pytest
import yaml

from _shared import reencode_with_keyframes
from fwstab.apps.hydra_app import compose_config
from fwstab.config import to_dataclass
from fwstab.data import Clip
from fwstab.data.clip import read_imu_csv, write_imu_csv
from fwstab.data.source import load_source
from fwstab.imu.data import ImuData
from fwstab.methods import build_method
from fwstab.motion.clock_sync import band_samples, sync_bands
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.prepare import working_camera
from fwstab.motion.rotation import flow_band_rotations
from fwstab.motion.sync import estimate_offset
from fwstab.stabilize import stabilize_source
from fwstab.stabilize.autosync import auto_sync, pair_stride, sync_frames
from fwstab.stabilize.options import StabilizeOptions
from fwstab.synth.faults import FaultsConfig, read_fault_truth
from fwstab.synth.generate import ClipSpec, VideoConfig

SMALL = VideoConfig(width=160, height=90, fps=30.0, duration_s=12.0)
PLAIN3D = {"_target_": "fwstab.smoothing.plain3d.Plain3D"}


def clock_faults(steps: int, ppm: float) -> FaultsConfig:
    over = ["synth/faults=clock", f"synth.faults.clock.steps={steps}", f"synth.faults.clock.drift_ppm=[{ppm},{ppm}]"]
    return to_dataclass(FaultsConfig, compose_config("synthesize", over).synth.faults, "synth.faults")


def frame_errors(src, clip_dir) -> np.ndarray:
    """Per frame (its middle row), the video time the IMU sample the source puts there actually measures,
    minus the frame's time (s; NaN in a gap a positive step leaves)."""
    tm = read_fault_truth(clip_dir).time_map
    mid = src.t_start + 0.5 * src.readout
    clock = src.clip.meta.clock
    t_imu = clock.to_imu(mid) if clock is not None else mid - src.time_offset
    return tm(t_imu) - mid


@pytest.fixture(scope="module")
def stepped(synthetic_clip):
    """12 s, 500 ppm, steps -142 ms at 3.45 s and -285 ms at 6.44 s (2.3 s and 3.0 s of video between)."""
    return synthetic_clip(ClipSpec("architecture", 3, SMALL, faults=clock_faults(2, 500.0)))


def test_drift_and_two_steps_are_recovered_at_every_frame(stepped):
    notes: list[str] = []
    src = auto_sync(load_source(stepped), notes, window_s=10.0, max_pairs=300)
    assert src.time_offset == 0.0 and src.clip.meta.clock is not None
    err = frame_errors(src, stepped)
    assert np.isfinite(err).all() and np.abs(err).max() < 1e-3, np.abs(err).max()
    clock = src.clip.meta.clock
    assert len(clock.steps) == 2 and clock.drift == pytest.approx(500e-6, abs=2.5e-4)
    np.testing.assert_allclose(clock.step_sizes, [-0.1423, -0.2850], atol=2e-3)
    assert re.fullmatch(
        r"sync: IMU offset -10\d\.\d\d ms \(drift \+\d+ ppm, 2 steps: -14\d\.\d ms at \d\.\d\d s, -28\d\.\d ms at "
        r"\d\.\d\d s; 8 windows(, \d outliers?)?, confidence 0\.\d\d\); the video turns \d\.\d\dx the gyro's rotation",
        notes[-1],
    ), notes
    # the Source carries the log on the video clock: every IMU consumer sees the mapping with offset 0
    np.testing.assert_allclose(src.imu.t, src.clip.imu().t)
    assert (np.diff(src.imu.t) > 0).all()


SHORT = VideoConfig(width=160, height=90, fps=60.0, duration_s=4.0)


@pytest.mark.parametrize(
    ("seed", "size", "at"),
    [(6, -0.2200, 0.800), (27, 0.2776, 3.150)],
    ids=["step-inside-the-first-window", "gap-inside-the-last-window"],
)
def test_a_step_in_the_first_or_last_window_of_a_short_clip(synthetic_clip, seed, size, at):
    """4 s at 60 fps, 1000 ppm: 4 windows of 1 s, the step inside the first (-220 ms at 0.80 s video) or the
    last one (+278 ms at 3.15 s: 0.28 s of video no sample measures), so that no window before (after) it is
    of its offset alone. Every frame but those the gap leaves unmeasured gets its own sample within 1 ms; the
    frames given none lie in the gap (give or take a frame), whose start is placed within 8 ms."""
    d = synthetic_clip(ClipSpec("architecture", seed, SHORT, faults=clock_faults(1, 1000.0)))
    tm = read_fault_truth(d).time_map
    assert tm.step_t_video()[0] == pytest.approx(at, abs=1e-3) and tm.step_size[0] == pytest.approx(size, abs=1e-4)
    notes: list[str] = []
    src = auto_sync(load_source(d), notes, window_s=10.0, max_pairs=300)
    clock = src.clip.meta.clock
    assert clock is not None and len(clock.steps) == 1 and "4 windows" in notes[-1], notes
    assert clock.step_sizes[0] == pytest.approx(size, abs=2e-3)
    mid = src.t_start + 0.5 * src.readout
    gap = (mid >= at) & (mid < at + max(size, 0.0))
    err = frame_errors(src, d)
    assert np.abs(err[~gap & np.isfinite(err)]).max() < 1e-3, (notes, clock)
    frame = 1 / 60.0
    assert ((mid[~np.isfinite(err)] >= at - frame) & (mid[~np.isfinite(err)] < at + max(size, 0.0) + frame)).all()
    if size > 0:  # the gap's start decides which samples are whose: placed within a few ms
        assert clock.step_t_video()[0] == pytest.approx(at, abs=8e-3)


def test_a_cached_single_offset_does_not_hide_the_drifting_clock(stepped, monkeypatch):
    # a prepared dataset's sync.yaml holds one offset; on a video long enough to split the whole flight wins
    import fwstab.stabilize.autosync as autosync

    monkeypatch.setattr(autosync, "cached_offset", lambda src: (-0.1, 0.99))
    src = auto_sync(load_source(stepped), [], window_s=10.0, max_pairs=300)
    assert src.clip.meta.clock is not None and len(src.clip.meta.clock.steps) == 2
    assert np.abs(frame_errors(src, stepped)).max() < 1e-3
    # a video too short to split still takes the cache's offset
    monkeypatch.setattr(autosync, "splits", lambda src, window_s, max_pairs: False)
    short = auto_sync(load_source(stepped), [], window_s=10.0, max_pairs=300)
    assert short.clip.meta.clock is None and short.time_offset == -0.1


def test_stabilize_syncs_the_whole_flight_and_the_coverage_is_judged_on_the_mapped_log(stepped, tmp_path):
    # a log that covers the video only just (as a real one): a single offset would leave frames uncovered
    clip = tmp_path / "tight"
    shutil.copytree(stepped, clip)
    tm = read_fault_truth(clip).time_map
    imu = read_imu_csv(clip / "imu.csv")
    t0, t1 = Clip.load(clip).video_span()
    keep = (tm(imu.t) >= t0 - 0.003) & (tm(imu.t) <= t1 + 0.003)
    write_imu_csv(clip / "imu.csv", ImuData(imu.t[keep], imu.gyro[keep], imu.accel[keep]))
    opts = StabilizeOptions(path_plot=False, overwrite=True)
    res = stabilize_source(clip, build_method(PLAIN3D), tmp_path / "o.mp4", opts)
    assert res.frames == (0, 360)
    assert any(n.startswith("sync: IMU offset") and "2 steps" in n for n in res.notes), res.notes
    assert not any("misses frame" in n for n in res.notes), res.notes


def _today(src, window_s: float, pairs: int) -> float:
    """The single-window sync's offset (the first window_s seconds, every s-th pair, its band rotations)."""
    cam = working_camera(src.camera, 320)
    stop = sync_frames(src, window_s)
    frames = src.clip.gray_frames((cam.width, cam.height), stop)
    rv, _, *bands = flow_band_rotations(
        frames, DISFlow(), cam, sync_bands(src.readout), pair_stride=pair_stride(stop, pairs)
    )
    s_a, s_b, r = band_samples(src.t_start, src.readout, np.arange(len(rv)), *bands)
    return estimate_offset(src.imu, s_a, s_b, r, gain=True).offset


@pytest.fixture(scope="module")
def clean(synthetic_clip, tmp_path_factory):
    """A clean 12 s clip, and a copy re-encoded with a keyframe every second (so windows can be spread)."""
    d = synthetic_clip(ClipSpec("open_space", 2, SMALL))
    gop = tmp_path_factory.mktemp("clean") / "gop30"
    shutil.copytree(d, gop)
    (gop / "video.mp4").unlink()
    reencode_with_keyframes(d / "video.mp4", gop / "video.mp4", 30, crf=16)
    return d, gop


def test_a_clean_clip_gets_the_single_window_offset(clean):
    whole, gop = clean
    # within the budget the windows tile the frames the single window reads: the same pairs, the same offset
    notes: list[str] = []
    src = load_source(whole)
    got = auto_sync(src, notes, window_s=20.0, max_pairs=300)
    assert got.clip.meta.clock is None and "8 windows of 45 frames over the video" in notes[-1], notes
    assert got.time_offset == pytest.approx(_today(src, 20.0, 300), abs=1e-9)
    truth = Clip.load(whole).gt().time_offset
    assert abs(got.time_offset - truth) < 5e-4
    # spread over the video by seeking (6 s of budget: 6 windows at keyframes): other frames, so not the same
    # offset as the first 6 s', but as close to the truth, and within 0.2 ms of it (0.105 ms apart in some
    # environments: the flow's float results move with the machine and the OpenCV build)
    notes = []
    src = load_source(gop)
    got = auto_sync(src, notes, window_s=6.0, max_pairs=180)
    assert got.clip.meta.clock is None and "6 windows of 30 frames over the video" in notes[-1], notes
    assert abs(got.time_offset - truth) < 5e-4
    assert abs(got.time_offset - _today(src, 6.0, 180)) < 2e-4


def test_the_sync_app_prints_the_windows_plots_offset_and_stores_the_clock(stepped, tmp_path):
    from fwstab.apps.sync import sync

    clip = tmp_path / "c"
    shutil.copytree(stepped, clip)
    cfg = compose_config("sync", [f"clip={clip}", f"plot={tmp_path / 'sync.png'}", "write_meta=true"])
    res = sync(cfg)
    assert res.kind == "drift + 2 steps" and (tmp_path / "sync.png").stat().st_size > 20_000
    meta = yaml.safe_load((clip / "meta.yaml").read_text())
    assert meta["time_offset"] == 0.0 and len(meta["clock"]["offsets_s"]) == 3
    # the clip now reads its IMU on the video clock: sync=meta stabilizes with it as it is
    src = load_source(clip)
    err = frame_errors(src, clip)
    assert np.nanmax(np.abs(err)) < 1e-3
    assert math.isclose(src.time_offset, 0.0)


@pytest.mark.slow
def test_a_minute_with_drift_and_two_steps_is_recovered_at_every_frame(synthetic_clip):
    """60 s at 320x180, 60 fps, +500 ppm, steps -276 ms at 14.2 s and -191 ms at 31.7 s (~3 min)."""
    video = VideoConfig(width=320, height=180, fps=60.0, duration_s=60.0)
    d = synthetic_clip(ClipSpec("architecture", 1, video, faults=clock_faults(2, 500.0)))
    notes: list[str] = []
    src = auto_sync(load_source(d), notes, window_s=10.0, max_pairs=300)
    err = frame_errors(src, d)
    assert np.isfinite(err).all() and np.abs(err).max() < 1e-3, np.abs(err).max()
    assert "8 windows" in notes[-1] and "2 steps" in notes[-1]


@pytest.mark.slow
def test_a_drifting_minute_is_no_longer_refused(synthetic_clip, tmp_path):
    """60 s at +2000 ppm with a log that covers the video only just: one offset from the first 10 s leaves
    the last ~0.1 s uncovered (the coverage check refused it); the whole-flight clock covers every frame."""
    video = VideoConfig(width=320, height=180, fps=60.0, duration_s=60.0)
    d = tmp_path / "c"
    shutil.copytree(synthetic_clip(ClipSpec("architecture", 7, video, faults=clock_faults(0, 2000.0))), d)
    tm = read_fault_truth(d).time_map
    imu = read_imu_csv(d / "imu.csv")
    t0, t1 = Clip.load(d).video_span()
    keep = (tm(imu.t) >= t0 - 0.003) & (tm(imu.t) <= t1 + 0.003)
    write_imu_csv(d / "imu.csv", ImuData(imu.t[keep], imu.gyro[keep], imu.accel[keep]))
    src = load_source(d)
    single = replace(src, time_offset=float(tm(np.array([5.0]))[0] - 5.0))
    _, b = single.covered_frames()
    assert src.n_frames - b > 3  # more than the bridged few
    res = stabilize_source(d, build_method(PLAIN3D), tmp_path / "o.mp4", StabilizeOptions(path_plot=False))
    assert res.frames == (0, 3600) and any(re.search(r"drift \+(199\d|200\d) ppm", n) for n in res.notes), res.notes


def test_plan_pairs_are_the_pairs_the_windows_decode_measures(tmp_path, synthetic_clip):
    """:func:`~fwstab.motion.clock_sync.plan_pairs` names the pairs ``ranged_flow_rotations`` returns for the
    same ranges and stride (joined where they overlap or touch, a range past the end cut) and which of them it
    measures."""
    from fwstab.io.video_ranges import packet_index
    from fwstab.motion.clock_sync import plan_pairs
    from fwstab.motion.rotation import ranged_flow_rotations

    clip = Clip.load(synthetic_clip(ClipSpec("pan", 3, SMALL)))
    cam = working_camera(clip.camera, 160)
    index = packet_index(clip.video_path)
    ranges = [(0, 20), (15, 31), (31, 40), (100, 111), (355, 400)]
    pair, rv, _ = ranged_flow_rotations(clip.video_path, ranges, DISFlow(preset="ultrafast"), cam, 4, None, 3, index)
    planned, on = plan_pairs(ranges, 3, index.n_frames)
    assert index.n_frames == 360 and len(pair) == 39 + 10 + 4
    np.testing.assert_array_equal(planned, pair)
    np.testing.assert_array_equal(on, np.isfinite(rv).all(axis=1))


@pytest.mark.parametrize("size", [(640, 360), (1920, 1080)])
@pytest.mark.parametrize("gop", [60, 400])
def test_large_frames_are_decoded_for_their_pairs_only(size, gop):
    """20 s at 60 fps, a keyframe every 60 frames, 10 s / 300 pairs of budget: at 640x360 8 windows of 75
    frames measure every other pair (600 frames decoded); at 1080p the same windows measure as many consecutive
    pairs, 38 frames each (304 decoded). Where the keyframes allow only 3 windows, each measures every pair of
    its 75 frames at both sizes."""
    from fwstab.io.video_ranges import PacketIndex
    from fwstab.motion.clock_sync import plan_pairs, plan_windows

    n = 1200
    index = PacketIndex(np.arange(n, dtype=np.int64), np.arange(0, n, gop, dtype=np.int64), 1 / 60, size[0] * size[1])
    plan = plan_windows(n, 60.0, 601, 300, index)
    small = plan_windows(n, 60.0, 601, 300, replace(index, pixels=640 * 360))
    decoded = sum(b - a for a, b in plan.ranges)
    _, on = plan_pairs(plan.ranges, plan.stride, n)
    assert [a for a, _ in plan.windows] == [a for a, _ in small.windows] and not plan.whole
    got = (len(plan.windows), plan.stride, decoded, int(on.sum()))
    if size == (640, 360) or gop == 400:
        assert got == {60: (8, 2, 600, 296), 400: (3, 1, 225, 222)}[gop] and plan == small
    else:
        assert got == (8, 1, 304, 296) and on.all()

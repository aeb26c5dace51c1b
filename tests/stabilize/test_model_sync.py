"""sync=auto with method=model: the offset comes from the model's own preparation (the one its network inputs
use), not from a second flow pass; a temporary preparation syncs on the app's ``sync_window_s`` /
``sync_pairs``."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import pytest

from fwstab.data import Clip
from fwstab.synth.generate import ClipSpec, VideoConfig


@pytest.fixture(scope="module")
def clip_dir(synthetic_clip) -> Path:
    return synthetic_clip(ClipSpec("pan", 21, VideoConfig(width=320, height=180, fps=30.0, duration_s=1.5)))


def test_the_models_preparation_gives_the_offset(clip_dir, tmp_path, monkeypatch):
    import fwstab.stabilize.autosync as autosync
    from fwstab.apps.stabilize import method_and_options
    from fwstab.stabilize.api import stabilize_source

    def no_flow_pass(*_a, **_k):
        raise AssertionError("sync=auto ran its own flow pass")

    monkeypatch.setattr(autosync, "flow_band_rotations", no_flow_pass)
    monkeypatch.setattr(autosync, "clip_band_rotations", no_flow_pass)
    method, opts = method_and_options(["method=model"])
    assert method.prepares_clip
    res = stabilize_source(clip_dir, method, tmp_path / "m.mp4", replace(opts, path_plot=False))
    note = next(n for n in res.notes if n.startswith("sync: IMU offset"))
    assert "from the method's preparation" in note, note
    est = float(re.search(r"offset ([+-][\d.]+) ms", note).group(1)) / 1e3
    true = Clip.load(clip_dir).gt().time_offset
    assert abs(est - true) < 2e-3, (est, true)
    assert res.stats.frames == Clip.load(clip_dir).n_frames


def test_the_preparation_syncs_on_the_apps_window_and_pairs(clip_dir, tmp_path):
    """``sync_window_s=1 sync_pairs=10`` (30 fps): the preparation's sync rests on the first 30 pairs, every
    3rd measured (the flow rotations of the others are not computed), and still finds the offset; the
    foreground pass then runs beside the flow (every pair's cleaned flow is written)."""
    import numpy as np
    import yaml

    from fwstab.apps.stabilize import method_and_options
    from fwstab.motion.prepare import PreparedClip
    from fwstab.stabilize.api import stabilize_source

    method, opts = method_and_options(["method=model", "sync_window_s=1", "sync_pairs=10"])
    method.scratch = tmp_path / "scratch"  # kept after the run (the run's own scratch folder is removed)
    res = stabilize_source(clip_dir, method, tmp_path / "m.mp4", replace(opts, path_plot=False))
    note = next(n for n in res.notes if n.startswith("sync: IMU offset"))
    est = float(re.search(r"offset ([+-][\d.]+) ms", note).group(1)) / 1e3
    assert abs(est - Clip.load(clip_dir).gt().time_offset) < 2e-3, (est, note)
    (prep,) = method._done.values()
    info = yaml.safe_load((prep.dir / "info.yaml").read_text())
    assert info["inference_only"] and info["sync_pairs"] == {"first": 30, "stride": 3}, info
    rv = PreparedClip(prep.dir).rotations()["rotvec"]
    measured = np.isfinite(rv).all(1)
    assert measured[:30:3].all() and measured.sum() == 10, np.nonzero(measured)
    clean = PreparedClip(prep.dir).flow_clean
    assert np.abs(np.asarray(clean[-5:], dtype=np.float32)).sum() > 0 and np.isfinite(np.asarray(clean)).all()


@pytest.fixture(scope="module")
def long_clip(synthetic_clip) -> Path:
    """Long enough for the whole-flight sync (8 windows of 1 s)."""
    return synthetic_clip(ClipSpec("pan", 21, VideoConfig(width=320, height=180, fps=30.0, duration_s=8.0)))


def test_the_whole_flight_sync_takes_its_pairs_from_the_models_preparation(long_clip, tmp_path, monkeypatch):
    """The model's preparation measures the whole-flight sync's pairs, so the sync decodes no frame of its own;
    the network's inputs are those of a run whose sync decodes its windows itself (the preparation is the
    same), and the offset moves only by what the sync's gray frames change (the preparation's: no deblocking,
    the luma resized before its range is mapped): under 0.1 ms here, both within 2 ms of the truth."""
    import numpy as np

    import fwstab.motion.rotation as rotation
    from fwstab.apps.stabilize import method_and_options
    from fwstab.motion.prepare import PreparedClip
    from fwstab.stabilize.api import stabilize_source

    decoded: list = []
    real = rotation.ranged_band_rotations
    monkeypatch.setattr(rotation, "ranged_band_rotations", lambda *a, **k: decoded.append(a[1]) or real(*a, **k))
    runs = {}
    for merged in (True, False):
        method, opts = method_and_options(["method=model"])
        if not merged:
            monkeypatch.setattr(method, "prepared_pairs", lambda *a, **k: None)
        method.scratch = tmp_path / f"scratch-{merged}"
        decoded.clear()
        res = stabilize_source(long_clip, method, tmp_path / f"m{merged}.mp4", replace(opts, path_plot=False))
        note = next(n for n in res.notes if n.startswith("sync: IMU offset"))
        assert "8 windows of 30 frames over the video" in note, note
        assert (decoded == []) == merged, decoded
        (prep,) = method._done.values()
        runs[merged] = (res.time_offset, PreparedClip(prep.dir), method, res)
    true = Clip.load(long_clip).gt().time_offset
    (a, pa, method, res), (b, pb, _, _) = runs[True], runs[False]
    assert abs(a - true) < 2e-3 and abs(b - true) < 2e-3 and abs(a - b) < 1e-4, (a, b, true)
    for name in ("flow_fwd", "flow_clean"):
        assert np.array_equal(pa.array(name), pb.array(name)), name
    assert np.array_equal(pa.rotations()["rotvec"], pb.rotations()["rotvec"], equal_nan=True)
    # the network over batches of windows gives what it gives one window at a time
    clip = Clip.load(long_clip)
    got = method.outputs(clip)
    method.batch = 1
    one = method.outputs(clip)
    assert np.array_equal(got[0], one[0]) and np.array_equal(got[1], one[1])


def test_the_preparation_measures_extra_pairs_as_the_sync_would(long_clip, tmp_path):
    """``prepare_clip(extra_pairs=...)``: the rotations of the pairs asked for are those of DIS medium on the
    preparation's gray frames, reused where its own sync measured the pair at the same step (pairs 0 and 3:
    every 3rd of the first 60), measured where not (4, 100, 101, 238: the last pair), with the rotations of 2
    bands of rows from the same fit, as the whole-flight sync's own pass makes them."""
    import numpy as np

    from fwstab.config import to_dataclass
    from fwstab.io.video import iter_luma_rgb
    from fwstab.methods.model import Model
    from fwstab.motion.flow.dis import DISFlow
    from fwstab.motion.prepare import PrepareConfig, prepare_clip, working_camera
    from fwstab.motion.rotation import flow_band_rotations

    clip = Clip.load(long_clip)
    pcfg = to_dataclass(PrepareConfig, Model().cfg["motion"]["prepare"], "prepare")
    cam = working_camera(clip.camera, pcfg.working_width)
    want = np.array([0, 3, 4, 100, 101, 238])
    fast = DISFlow(preset="fast")
    got = prepare_clip(clip, tmp_path / "p", fast, None, pcfg, None, True, True, 2.0, 20, (want, 4, 2)).pairs
    size = (cam.width, cam.height)
    gray = [g for g, _ in iter_luma_rgb(clip.video_path, size, None, threads="SLICE", skip_loop_filter=True)]
    ref = flow_band_rotations(gray, DISFlow(), cam, 2, step=4)
    assert got is not None and [a.shape for a in got] == [(6, 3), (6, 2), (6, 2, 3), (6, 2, 2)]
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_array_equal(a, b[want])


def test_a_stepped_clock_found_on_the_preparations_pairs_is_fitted_on_the_syncs_own_frames(
    synthetic_clip, tmp_path, monkeypatch
):
    """12 s, 500 ppm and two steps: the whole-flight sync on the pairs the model's preparation measured finds a
    clock that moves, so it is fitted again on the windows decoded by the sync itself (as without the model's
    pairs) and finds both steps; the log moved onto the video clock then gets a preparation of its own (its
    foreground pass and windows read that log), whose own sync finds no offset left."""
    import yaml

    import fwstab.motion.rotation as rotation
    from fwstab.apps.hydra_app import compose_config
    from fwstab.apps.stabilize import method_and_options
    from fwstab.config import to_dataclass
    from fwstab.stabilize.api import stabilize_source
    from fwstab.synth.faults import FaultsConfig

    over = ["synth/faults=clock", "synth.faults.clock.steps=2", "synth.faults.clock.drift_ppm=[500.0,500.0]"]
    faults = to_dataclass(FaultsConfig, compose_config("synthesize", over).synth.faults, "synth.faults")
    small = VideoConfig(width=160, height=90, fps=30.0, duration_s=12.0)
    d = synthetic_clip(ClipSpec("architecture", 3, small, faults=faults))
    decoded: list = []
    real = rotation.ranged_band_rotations
    monkeypatch.setattr(rotation, "ranged_band_rotations", lambda *a, **k: decoded.append(a[1]) or real(*a, **k))
    method, opts = method_and_options(["method=model"])
    method.scratch = tmp_path / "scratch"
    res = stabilize_source(d, method, tmp_path / "m.mp4", replace(opts, path_plot=False))
    note = next(n for n in res.notes if n.startswith("sync: IMU offset"))
    assert "2 steps" in note and "8 windows" in note, note
    assert decoded[:1] == [[(0, 301)]], decoded  # the sync's windows (too few keyframes: the first 10 s, tiled)
    raw, clocked = method._done.values()
    offsets = [yaml.safe_load((p.dir / "sync.yaml").read_text())["offset"] for p in (raw, clocked)]
    assert raw.dir != clocked.dir and offsets[0] < -0.05 and abs(offsets[1]) < 2e-3, offsets
    assert res.time_offset == 0.0 and res.stats.frames == Clip.load(d).n_frames


def test_the_network_reads_the_log_at_the_runs_offset(clip_dir, tmp_path, monkeypatch):
    """A given ``time_offset`` (or the run's sync) is the offset the network's windows read the log with, not
    the preparation's own estimate: two offsets 10 ms apart give windows whose real camera differs by the
    gyro's rotation over those 10 ms, each equal to the windows built at that offset."""
    import numpy as np

    from fwstab.apps.stabilize import method_and_options
    from fwstab.methods.model import Model
    from fwstab.stabilize.api import stabilize_source
    from fwstab.training.windows import ClipWindows

    seen, given = [], []
    orig = Model.clip_windows

    def capture(self, clip, *a, **k):
        cw = orig(self, clip, *a, **k)
        at_given = ClipWindows(cw.clip, self._prepared(clip), cw.cfg, offset=given[-1])
        seen.append((cw.q_rows.copy(), at_given.q_rows))
        return cw

    monkeypatch.setattr(Model, "clip_windows", capture)
    true = Clip.load(clip_dir).gt().time_offset
    for k, off in enumerate((true, true + 0.010)):
        given.append(off)
        method, opts = method_and_options(["method=model", f"time_offset={off}"])
        stabilize_source(clip_dir, method, tmp_path / f"m{k}.mp4", replace(opts, path_plot=False))
    (a, a_ref), (b, b_ref) = seen
    moved = np.degrees(2 * np.arccos(np.clip(np.abs((a * b).sum(-1)), 0, 1)))
    assert moved.max() > 0.05, moved.max()  # the pan turns the camera several deg/s
    assert np.allclose(a, a_ref, atol=1e-12) and np.allclose(b, b_ref, atol=1e-12)


def test_an_untrusted_sync_leaves_the_network_on_its_preparations_offset(clip_dir, tmp_path, monkeypatch):
    """A sync that ran and was not trusted (confidence below the bar: the offset kept is no estimate) does not
    move the network's windows: they read the log at the preparation's own offset."""
    import numpy as np

    import fwstab.stabilize.api as api
    from fwstab.apps.stabilize import method_and_options
    from fwstab.methods.model import Model
    from fwstab.stabilize.api import stabilize_source
    from fwstab.training.windows import ClipWindows

    synced = api.synced_source

    def untrusted(src, method, opts, notes):
        s, frames = synced(src, method, opts, notes)
        return replace(s, time_offset=0.0, sync_confidence=0.1), frames

    seen = []
    orig = Model.clip_windows

    def capture(self, clip, *a, **k):
        cw = orig(self, clip, *a, **k)
        seen.append((cw.q_rows.copy(), ClipWindows(cw.clip, self._prepared(clip), cw.cfg).q_rows))
        return cw

    monkeypatch.setattr(api, "synced_source", untrusted)
    monkeypatch.setattr(Model, "clip_windows", capture)
    method, opts = method_and_options(["method=model"])
    stabilize_source(clip_dir, method, tmp_path / "m.mp4", replace(opts, path_plot=False))
    ((got, prep_offset),) = seen
    assert np.allclose(got, prep_offset, atol=1e-12)
    assert abs(Clip.load(clip_dir).gt().time_offset) > 0.02  # offset 0 would read the log far off


def test_a_video_whose_deblocking_matters_is_synced_on_the_syncs_own_decode(synthetic_clip, tmp_path, monkeypatch):
    """CRF 40: the preparation's gray frames (no deblocking) differ from the sync's own by 2.1 gray levels (the
    clean clip's by 0.3), and the whole-flight sync on them finds another offset (-143.73 against -143.65 ms
    here; on the benchmark's CRF 40 clips 0.1-0.5 ms worse, one confidence below the trust bar). So the model's
    sync decodes its own windows there and its offset is the classical sync's (``gyroflow_default``'s) to the
    last bit, whether the sync smooths the frames (as it does a blocky video's) or not; the clean clip keeps the
    preparation's pairs (the whole-flight test above)."""
    import fwstab.methods.model as model
    import fwstab.motion.rotation as rotation
    from fwstab.apps.hydra_app import compose_config
    from fwstab.apps.stabilize import method_and_options
    from fwstab.config import to_dataclass
    from fwstab.data.source import load_source
    from fwstab.motion.prepare import working_camera
    from fwstab.stabilize.api import synced_source
    from fwstab.synth.faults import FaultsConfig

    faults = to_dataclass(FaultsConfig, compose_config("synthesize", ["synth/faults=compression"]).synth.faults, "f")
    d = synthetic_clip(ClipSpec("pan", 21, VideoConfig(width=320, height=180, fps=30.0, duration_s=4.0), faults=faults))
    cam = working_camera(Clip.load(d).camera, 320)
    size = (cam.width, cam.height)
    gaps = [model.decode_gap(Clip.load(c).video_path, size, True) for c in (d, long_clip_dir(synthetic_clip))]
    assert gaps[0] > model.MAX_DECODE_GAP > gaps[1], gaps
    decoded: list = []
    real = rotation.ranged_band_rotations
    monkeypatch.setattr(rotation, "ranged_band_rotations", lambda *a, **k: decoded.append(a[1]) or real(*a, **k))

    def synced(name: str, scratch: str):
        method, opts = method_and_options([f"method={name}"])
        method.scratch = tmp_path / scratch
        decoded.clear()
        src, _ = synced_source(load_source(d), method, opts, [])
        return src.time_offset, list(decoded)

    MAX_SYNC_GAP = rotation.MAX_SYNC_GAP
    monkeypatch.setattr(rotation, "MAX_SYNC_GAP", float("inf"))  # first the sync on the frames as decoded
    rotation._sync_sigma.cache_clear()
    classical, _ = synced("gyroflow_default", "g")
    own, dec = synced("model", "m")
    assert dec != [] and own == classical, (own, classical, dec)
    monkeypatch.setattr(model, "MAX_DECODE_GAP", float("inf"))  # the preparation's frames taken anyway
    merged, dec = synced("model", "m2")
    assert dec == [] and abs(merged - classical) > 5e-5, (merged, classical)  # 0.08 ms
    # as shipped, the sync smooths this blocky video's frames: the model's sync again decodes its own
    monkeypatch.setattr(rotation, "MAX_SYNC_GAP", MAX_SYNC_GAP)
    rotation._sync_sigma.cache_clear()
    smoothed, _ = synced("gyroflow_default", "g2")
    own, dec = synced("model", "m3")
    assert dec != [] and own == smoothed != classical, (own, smoothed, classical)


def long_clip_dir(synthetic_clip) -> Path:
    return synthetic_clip(ClipSpec("pan", 21, VideoConfig(width=320, height=180, fps=30.0, duration_s=8.0)))

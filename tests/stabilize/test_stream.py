"""The streaming path (fwstab.stabilize.stream): method=causal planned, zoomed and mapped chunk by chunk inside
the transcode gives the same output as the whole-clip path, and its first grid comes before the path is done."""

from __future__ import annotations

import math

import av
import numpy as np
import pytest
from hydra import compose, initialize_config_module

from fwstab.apps.stabilize import stabilize
from fwstab.data.source import load_source
from fwstab.methods import PlanContext
from fwstab.methods.optimal import Optimal
from fwstab.methods.smoother import SmootherMethod
from fwstab.smoothing.causal import Causal
from fwstab.smoothing.gyroflow_default import GyroflowDefault
from fwstab.stabilize.stream import path_stream, streamed_grids
from fwstab.synth.generate import ClipSpec, VideoConfig
from fwstab.warp.grid import GridOptions
from fwstab.warp.zoom import AdaptiveZoom, FixedZoom
from fwstab.warp.zoom_stream import ZoomStream


@pytest.fixture
def clip(synthetic_clip):
    return synthetic_clip(ClipSpec("roll", 21, VideoConfig(width=160, height=90, fps=30.0, duration_s=3.0)))


def _cfg(overrides):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        return compose("stabilize", overrides=overrides)


def _frames(path):
    with av.open(str(path)) as c:
        return [f.to_ndarray(format="yuv420p") for f in c.decode(video=0)]


@pytest.mark.parametrize("lock", [[], ["horizon_lock=0.7", "pitch_lock=0.3"]])
def test_streamed_and_whole_clip_outputs_are_identical(clip, tmp_path, lock):
    base = [f"input={clip}", "time_offset=0.0", "sync=meta", "path_plot=false", "method=causal", *lock]
    base += ["method.lookahead=3", "warp.zoom.max_zoom=1.05"]  # some frames over the limit: the note in both
    base += ["warp.zoom.limit_iterations=0"]  # (the whole-clip path would re-plan them; a stream cannot)
    base += ["encoder.crf=0"]  # lossless: x264's lossy output of this tiny clip differs between identical runs
    runs = {}
    for sp in ("true", "false"):
        runs[sp] = stabilize(_cfg([*base, f"out={tmp_path / f'{sp}.mp4'}", f"stream_path={sp}"]))
    a, b = (np.load(tmp_path / f"{sp}.path.npz") for sp in ("true", "false"))
    assert a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files)
    assert np.array_equal(runs["true"].zoom, runs["false"].zoom)
    zoom_notes = [[n for n in r.notes if "need more zoom" in n] for r in runs.values()]
    assert zoom_notes[0] == zoom_notes[1] and len(zoom_notes[0]) == 1
    fa, fb = _frames(tmp_path / "true.mp4"), _frames(tmp_path / "false.mp4")
    assert len(fa) == len(fb) == 90 and all(np.array_equal(x, y) for x, y in zip(fa, fb, strict=True))


class _Counting:
    def __init__(self, inner):
        self.inner, self.pushes, self.lookahead = inner, 0, inner.lookahead

    def push(self, t, q):
        self.pushes += 1
        return self.inner.push(t, q)

    def finish(self):
        return self.inner.finish()


def test_the_first_grid_comes_after_the_look_ahead_not_the_whole_path(clip):
    src = load_source(clip, time_offset=0.0)
    ctx = PlanContext(src, (0, src.n_frames), np.linspace(0.0, 89.0, 9))
    L, chunk, fps = 3, 8, float(src.fps)
    stream = _Counting(SmootherMethod(Causal(lookahead=L)).path_stream())
    zs = ZoomStream(AdaptiveZoom(smoothing_s=0.2), src.camera, 160, 90, fps)
    grids, got = streamed_grids(ctx, stream, zs, (160, 90), GridOptions(batch=4), chunk=chunk)
    next(grids)
    need = L + zs.lookahead + 4  # frames of path before the first batch of 4 grids can be made
    assert stream.pushes == math.ceil(need / chunk) < math.ceil(src.n_frames / chunk)
    assert len(list(grids)) == src.n_frames - 1 and len(got.zooms()) == src.n_frames


def test_only_bounded_look_ahead_methods_stream():
    assert path_stream(SmootherMethod(Causal(lookahead=3)), AdaptiveZoom(), 0.0, 0.0) is not None
    assert (
        path_stream(SmootherMethod(GyroflowDefault()), AdaptiveZoom(), 0.0, 0.0) is None
    )  # forward-backward, global max
    assert (
        path_stream(SmootherMethod(Causal(lookahead=3)), AdaptiveZoom(), 0.5, 0.0) is not None
    )  # the lock streams too
    assert path_stream(Optimal(), AdaptiveZoom(), 0.0, 0.0) is None  # a whole-clip solve
    assert path_stream(SmootherMethod(Causal(lookahead=3)), FixedZoom(), 0.0, 0.0) is not None  # the live zoom


def test_a_fixed_zoom_streams_to_the_whole_clip_output(clip, tmp_path):
    base = [f"input={clip}", "time_offset=0.0", "sync=meta", "path_plot=false", "method=causal", "encoder.crf=0"]
    base += ["warp/zoom=fixed", "warp.zoom.zoom=1.15"]
    runs = {
        sp: stabilize(_cfg([*base, f"out={tmp_path / f'{sp}.mp4'}", f"stream_path={sp}"])) for sp in ("true", "false")
    }
    a, b = (np.load(tmp_path / f"{sp}.path.npz") for sp in ("true", "false"))
    assert all(np.array_equal(a[k], b[k]) for k in a.files)
    assert np.array_equal(runs["true"].zoom, np.full(90, 1.15)) and np.array_equal(
        runs["false"].zoom, runs["true"].zoom
    )
    assert not any("cannot be streamed" in n for n in runs["true"].notes)
    fa, fb = _frames(tmp_path / "true.mp4"), _frames(tmp_path / "false.mp4")
    assert len(fa) == 90 and all(np.array_equal(x, y) for x, y in zip(fa, fb, strict=True))

"""Replays through the live loop: path=plain has the offline streamed causal plan's path at the live zoom; at
the real pace every frame comes out about L frames after it arrived, playable."""

from __future__ import annotations

import time

import av
import numpy as np
import pytest
from hydra import compose, initialize_config_module

from fwstab.apps.stabilize import stabilize
from fwstab.live.feed import replay_feed
from fwstab.live.run import LiveOptions, causal_stream, run_live


def _decoded(path):
    with av.open(str(path)) as c:
        return sum(1 for _ in c.decode(video=0))


@pytest.mark.parametrize("lookahead", [0, 3])
def test_a_plain_replay_has_the_offline_streamed_plan_at_the_live_zoom(live_clip, tmp_path, lookahead):
    over = [
        f"input={live_clip}",
        "time_offset=0.0",
        "sync=meta",
        "path_plot=false",
        "method=causal",
        f"method.lookahead={lookahead}",
        "stream_path=true",
        "warp/zoom=fixed",
        "warp.zoom.zoom=1.15",
        f"out={tmp_path / 'offline.mp4'}",
    ]
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        stabilize(compose("stabilize", overrides=over))
    off = np.load(tmp_path / "offline.path.npz")
    res = run_live(
        replay_feed(str(live_clip), None),
        causal_stream(0.25, lookahead),
        str(tmp_path / "live.mp4"),
        LiveOptions(path="plain", zoom=1.15, status=False),
    )
    assert res.stats.frames_out == len(off["t"]) == 90
    assert np.array_equal(res.t, off["t"])
    assert np.abs(res.q_real - off["q_real"]).max() < 1e-12  # the gyro integrated as it came: rounding only
    assert np.abs(res.q_virtual - off["q_virtual"]).max() < 1e-12
    assert res.imu.late == res.imu.malformed == res.held == 0
    assert _decoded(tmp_path / "live.mp4") == 90


def test_a_realtime_replay_outputs_every_frame_about_the_look_ahead_after_it_arrived(live_clip, tmp_path):
    t0 = time.monotonic()
    res = run_live(
        replay_feed(str(live_clip), None, realtime=True),
        causal_stream(0.25, 3),
        str(tmp_path / "rt.mp4"),
        LiveOptions(status=False),
    )
    wall = time.monotonic() - t0
    s = res.summary()
    assert s["frames_out"] == s["frames_in"] == 90 and s["dropped"] == 0 and s["end"] == "end"
    assert wall >= 1.5  # paced: 90 frames at 60 fps
    lat = np.asarray(res.stats.latency)
    assert lat.min() > 0.0 and np.median(lat) >= 3 / 60 - 0.002  # a frame waits for the 3 after it
    assert np.median(lat) < 3 / 60 + 0.1
    assert lat[-1] < np.median(lat)  # the last frames wait for no later one (the path's end)
    assert _decoded(tmp_path / "rt.mp4") == 90

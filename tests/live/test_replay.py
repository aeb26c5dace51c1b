"""Replays through the live loop: path=plain has the offline streamed causal plan's path at the live zoom (and so
its ground-truth figures); at the real pace every frame comes out about L frames after it arrived, playable; the
status line."""

from __future__ import annotations

import time

import av
import numpy as np
import pytest
from hydra import compose, initialize_config_module

from fwstab.apps.live import live
from fwstab.apps.stabilize import stabilize
from fwstab.data.clip import Clip
from fwstab.errors import InputError
from fwstab.live.feed import replay_feed
from fwstab.live.run import LiveOptions, causal_stream, run_live
from fwstab.metrics.evaluate import ground_truth_metrics, load_virtual_path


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
    live_over = [f"source={live_clip}", f"out={tmp_path / 'live.mp4'}", "path=plain", "zoom=1.15", "status=false"]
    live_over += ["method=causal", f"method.lookahead={lookahead}"]
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        stabilize(compose("stabilize", overrides=over))
        res = live(compose("live", overrides=live_over))  # fwstab live, as the command runs it
    off = np.load(tmp_path / "offline.path.npz")
    assert res.stats.frames_out == len(off["t"]) == 90
    assert np.array_equal(res.t, off["t"])
    assert np.abs(res.q_real - off["q_real"]).max() < 1e-12  # the gyro integrated as it came: rounding only
    assert np.abs(res.q_virtual - off["q_virtual"]).max() < 1e-12
    assert res.imu.late == res.imu.malformed == res.held == 0
    assert _decoded(tmp_path / "live.mp4") == 90
    # the same ground-truth figures from the two path files (fwstab evaluate's)
    clip = Clip.load(live_clip)
    figs = [ground_truth_metrics(clip, load_virtual_path(tmp_path / f"{n}.path.npz")) for n in ("offline", "live")]
    for k in ("attenuation_db", "jitter_deg_s", "deviation_deg"):
        assert np.isfinite(figs[0][k]) and figs[1][k] == pytest.approx(figs[0][k], rel=1e-9, abs=1e-9), k
    # (L=3 here: attenuation -2.50 dB, jitter 135.1 deg/s, deviation 15.76 deg on both: a 1.5 s roll clip)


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


def test_the_status_line_shows_the_latency_and_the_imu_counts(live_clip, tmp_path, capsys):
    """``status=true`` (a terminal's default): the rich status line on standard error with the frames, the rate,
    the latency median / p99 against the budget (the look-ahead + 15 ms), the IMU counters, the frames held and
    bridged, and the offset."""
    res = run_live(
        replay_feed(str(live_clip), None),
        causal_stream(0.25, 3),
        str(tmp_path / "status.mp4"),
        LiveOptions(status=True),
    )
    err = " ".join(capsys.readouterr().err.split())  # (rich wraps the line to the console's width)
    med, p99 = res.stats.recent()
    assert f"live: {res.stats.frames_out} frames" in err and res.stats.frames_out == 90
    assert f"latency median {med * 1e3:.1f} ms p99 {p99 * 1e3:.1f} ms (budget 65)" in err
    assert f"IMU {res.imu.received} received, {res.imu.used} used" in err and "held 0, bridged 0; offset 0.0 ms" in err


def test_the_video_and_the_imu_cannot_both_be_standard_input(tmp_path):
    over = ["source=-", "imu=-", f"out={tmp_path / 'o.mp4'}", "lens={model: pinhole, fx: 100, fy: 100, cx: 96, cy: 54}"]
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose("live", overrides=over)
    with pytest.raises(InputError, match="source=- and imu=- cannot both read standard input"):
        live(cfg)
    assert not (tmp_path / "o.mp4").exists()

"""``orientation=auto``: the IMU's axes chosen by the live start-up sync (:mod:`fwstab.live.sync`), the frames
before it a still camera (:mod:`fwstab.live.track`). Real-pace replays of a synthetic clip whose log is written in
the IMU's ``yXZ`` axes, against the same replay with the orientation given; a still camera; the config check."""

from __future__ import annotations

import logging
from dataclasses import replace

import av
import numpy as np
import pytest
from hydra import compose, initialize_config_module

from _shared import with_frames_edited
from fwstab.apps.live import live, report
from fwstab.errors import InputError
from fwstab.geometry.rotations import qconj, qmul
from fwstab.imu.data import ImuData
from fwstab.live.feed import replay_feed
from fwstab.live.imu import ImuBuffer
from fwstab.live.replay import imu_replay
from fwstab.live.run import LiveOptions, causal_stream, run_live
from fwstab.live.sync import SyncOptions
from fwstab.live.track import LiveTrack
from fwstab.synth.generate import ClipSpec, VideoConfig

TRUTH = "yXZ"
OPTS = LiveOptions(status=False, sync=SyncOptions(mode="auto", startup_s=1.0))


def _deg(a, b):
    return np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0, 1)))


def _steps(q):
    return _deg(q[:-1], q[1:])


@pytest.fixture
def clip_yxz(synthetic_clip):
    """4 s of the architecture flight (rotation about every axis), its log in the IMU's ``yXZ`` axes."""
    video = VideoConfig(width=192, height=108, fps=60.0, duration_s=4.0)
    return synthetic_clip(ClipSpec("architecture", 21, video, imu_orientation=TRUTH))


def _replay(clip, tmp_path, orientation, name, zero_gyro=False, status=False):
    feed = replay_feed(str(clip), None, orientation=orientation, realtime=True)
    if zero_gyro:  # the IMU of a still camera
        t = np.arange(-0.2, float(feed.times[-1]) + 0.2, 0.002) - feed.time_offset
        still = ImuData(t, np.zeros((len(t), 3)))
        feed.readers = [imu_replay(still, feed.buffer, feed.time_offset, float(feed.times[0]), feed.clock0, True)]
    return run_live(feed, causal_stream(0.25, 3), str(tmp_path / name), replace(OPTS, status=status))


def test_the_orientation_is_chosen_at_start_up_and_the_camera_then_matches_the_given_one(clip_yxz, tmp_path, caplog):
    """The log in ``yXZ``: the start-up search (after 1 s of video) chooses ``yXZ``; until then each frame is a
    still camera (the output unstabilized: the path at the identity), from the switch on the real camera is the
    run with ``orientation=yXZ``'s to within hundredths of a degree (both aligned at the first frame after it:
    0.05 deg at most), and the switch itself has no jump (the real camera's step there no larger than its
    largest elsewhere, the path's under a quarter of a degree)."""
    with caplog.at_level(logging.INFO, logger="fwstab.live.sync"):
        auto = _replay(clip_yxz, tmp_path, "auto", "auto.mp4")
    given = _replay(clip_yxz, tmp_path, None, "given.mp4")  # the clip's own meta.yaml: yXZ
    k = auto.orientation_pending
    assert auto.orientation == TRUTH and given.orientation == "XYZ" and given.orientation_pending == 0
    assert 60 <= k <= 180 and auto.stats.frames_out == given.stats.frames_out == 240  # (84-123 here, with the load)
    assert any(f"IMU orientation {TRUTH} chosen by the sync search" in r.getMessage() for r in caplog.records)
    assert np.abs(auto.q_real[:k] - [1.0, 0.0, 0.0, 0.0]).max() == 0.0 and _steps(auto.q_virtual[: k - 3]).max() < 1e-9
    a = qmul(qconj(auto.q_real[k])[None], auto.q_real[k:])
    b = qmul(qconj(given.q_real[k])[None], given.q_real[k:])
    assert _deg(a, b).max() < 0.2  # (0.05)
    real, path = _steps(auto.q_real), _steps(auto.q_virtual)
    assert real[k - 1] <= _steps(given.q_real).max()  # (0.96 deg; the given run's steps up to 3.6)
    assert path[k - 3 : k + 3].max() < 0.5 and path.max() < 0.5  # (0.23 at the switch, 0.28 at most)
    s = auto.summary()
    assert s["orientation"] == TRUTH and s["orientation_pending_frames"] == k
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="fwstab.apps.live"):
        report(auto)  # the end of the run
    assert f"orientation=auto: IMU orientation {TRUTH} (the first {k} frames unstabilized)" in caplog.text


def _frozen(clip, copy_clip):
    """A copy of ``clip`` whose every frame is its first (a still camera)."""
    out = copy_clip(clip, "still")
    first: list = []

    def still(i, img):
        if not first:
            first.append(img)
        return first[0]

    with_frames_edited(out, still)
    return out


def test_a_still_camera_keeps_the_orientation_pending(clip_yxz, copy_clip, tmp_path, caplog, capsys):
    """A still camera (every frame the first, the gyro zero): no orientation can be told; one warning, the search
    retried at each estimate due, every frame comes out unstabilized (the real camera the identity throughout) and
    the result, the status line and the end line say the orientation is still pending."""
    with caplog.at_level(logging.WARNING, logger="fwstab.live.sync"):
        res = _replay(_frozen(clip_yxz, copy_clip), tmp_path, "auto", "still.mp4", zero_gyro=True, status=True)
    assert "orientation pending (" in " ".join(capsys.readouterr().err.split())
    assert res.orientation is None and res.orientation_pending == res.stats.frames_out == 240
    assert np.abs(res.q_real - [1.0, 0.0, 0.0, 0.0]).max() == 0.0 and not res.sync
    said = [r.getMessage() for r in caplog.records if "orientation=auto" in r.getMessage()]
    assert len(said) == 1 and "cannot tell it" in said[0] and "unstabilized" in said[0]
    assert res.summary()["orientation"] is None
    with caplog.at_level(logging.WARNING, logger="fwstab.apps.live"):
        report(res)
    assert "could not tell the IMU orientation; all 240 frames are unstabilized" in caplog.text
    with av.open(str(tmp_path / "still.mp4")) as c:
        assert sum(1 for _ in c.decode(video=0)) == 240


def test_orientation_auto_needs_the_automatic_sync(live_clip, tmp_path):
    over = [f"source={live_clip}", f"out={tmp_path / 'o.mp4'}", "orientation=auto", "status=false"]
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose("live", overrides=over)
    with pytest.raises(InputError, match=r"^orientation=auto is chosen by the start-up sync: it needs sync.mode=auto$"):
        live(cfg)
    with pytest.raises(InputError, match=r"needs sync\.mode=auto"):  # the loop's own check (the API)
        run_live(
            replay_feed(str(live_clip), None, orientation="auto"),
            causal_stream(0.25, 3),
            str(tmp_path / "p.mp4"),
            replace(OPTS, sync=SyncOptions()),
        )
    assert not (tmp_path / "o.mp4").exists() and not (tmp_path / "p.mp4").exists()


def test_the_track_re_maps_its_samples_and_continues_from_the_identity():
    """Pending: the kept samples in the IMU's axes, each frame the identity, the network's samples zeros. The
    buffer's orientation set: the samples re-mapped (``yXZ``: the camera's x is the IMU's -y), integrated again,
    and the first frame after the switch is the rotation since the last pending frame (here 1 rad/s about the
    camera's x for 10 ms)."""
    buf = ImuBuffer(None)
    for t in np.arange(0.0, 0.5, 0.002):
        buf.add(t, (0.0, -1.0, 0.0))  # the IMU's -y: the camera's +x in yXZ
    tr = LiveTrack(buf)
    tr.extend_to(0.2)
    _, q, _, held = tr.frame(0.1, 100, 0.0, np.array([0.0, 99.0]), 0.0)
    assert np.array_equal(q, [1.0, 0.0, 0.0, 0.0]) and not held and tr.pending == 1
    assert not tr.samples(np.array([0.1]), 0.0).any() and np.allclose(tr.recent(0.0, 0.2).gyro, [0.0, -1.0, 0.0])
    buf.set_orientation(TRUTH)
    tr.extend_to(0.3)
    assert np.allclose(tr.g, [1.0, 0.0, 0.0]) and np.allclose(tr.samples(np.array([0.15]), 0.0)[0, :3], [1, 0, 0])
    _, q, _, _ = tr.frame(0.11, 100, 0.0, np.array([0.0, 99.0]), 0.0)
    assert tr.pending == 1 and np.allclose(q, [np.cos(0.005), np.sin(0.005), 0.0, 0.0], atol=1e-9)

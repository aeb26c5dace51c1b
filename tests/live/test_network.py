"""fwstab live on live feeds over the loopback interface and a pipe: a video and its IMU streamed at their real
pace; IMU packets lost, reordered, late and malformed; the IMU stopping; the source stalling or ending;
SIGINT / SIGTERM finalising the output."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import av
import numpy as np
import pytest

from _shared import ctrl_c_default
from fwstab.data.clip import Clip
from fwstab.errors import InputError
from fwstab.geometry.rotations import qconj, qmul
from fwstab.imu.data import ImuData
from fwstab.live.bridge import BridgeOptions
from fwstab.live.feed import live_feed, replay_feed
from fwstab.live.replay import imu_replay, mpegts_shift, rtp_sdp, send_imu, send_video
from fwstab.live.run import LiveOptions, causal_stream, run_live
from fwstab.live.sync import SyncOptions
from fwstab.synth.generate import ClipSpec, VideoConfig

SHIFT = 100.0  # the IMU sender's clock runs this far ahead of the recording's


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _lens(clip: Path) -> dict:
    d = Clip.load(clip).meta.camera.to_dict()
    return {k: d[k] for k in ("model", "fx", "fy", "cx", "cy", "dist")}


def _frames(path: Path) -> int:
    with av.open(str(path)) as c:
        return sum(1 for _ in c.decode(video=0))


def _senders(clip: Path, video_dst, imu_port: int, clock0: float, mangle=None, frames=None, rate=1.0):
    """Threads playing the clip's video and log from ``clock0``."""
    meta, imu = Clip.load(clip).meta, Clip.load(clip).imu()
    video = str(Clip.load(clip).video_path)
    v = threading.Thread(target=send_video, args=(video, video_dst), kwargs={"clock0": clock0, "frames": frames})
    i = threading.Thread(
        target=send_imu,
        args=(imu, f"udp://127.0.0.1:{imu_port}", meta.time_offset, 0.0, clock0),
        kwargs={"clock_shift": SHIFT, "mangle": mangle, "clock_rate": rate},
    )
    return [v, i]


def _live_udp(clip, tmp_path, name, mangle=None, frames=None, sync=None, offset=None, rate=1.0, imu_wait_s=0.02):
    vport, iport = _port(), _port()
    if offset is None:  # meta.yaml's (0), on the receiver's clocks: t_video = t_imu + offset
        offset = mpegts_shift(str(Clip.load(clip).video_path)) - SHIFT
    got: dict = {}

    def receive():
        feed = live_feed(
            f"udp://127.0.0.1:{vport}",
            f"udp://127.0.0.1:{iport}",
            lens=_lens(clip),
            readout=Clip.load(clip).meta.readout,
            time_offset=offset,
            stall_s=0.7,
        )
        got["res"] = run_live(
            feed,
            causal_stream(0.25, 3),
            str(tmp_path / name),
            LiveOptions(status=False, sync=sync or SyncOptions(), imu_wait_s=imu_wait_s),
        )

    rx = threading.Thread(target=receive)
    rx.start()
    time.sleep(0.5)  # the receiver listening
    senders = _senders(clip, f"udp://127.0.0.1:{vport}", iport, time.monotonic() + 0.05, mangle, frames, rate)
    for s in senders:
        s.start()
    for s in senders:
        s.join()
    rx.join(20)
    return got["res"]


def _mangle(i, line):
    if 300 <= i < 306 or i % 41 == 0:  # lost (300..305: a 14 ms gap)
        return []
    if i % 29 == 0:
        return [(0.003, line)]  # 3 ms late: overtaken by the next one (reordered)
    if i % 97 == 0:
        return [
            (1.0, line)
        ]  # far too late (beyond the receiver's lag on a loaded machine): its frames were made without it
    if i == 124:
        return [(0.0, line), (0.0, "not,a,sample")]
    return [(0.0, line)]


def test_a_udp_video_and_imu_at_their_real_pace_with_imu_packets_lost_reordered_late(live_clip, tmp_path, caplog):
    # (the IMU waited for up to 0.1 s: on a loaded machine the sender's thread may lag the video's by more than
    # the default 20 ms, and the frames it leaves uncovered are bridged from this small clip's coarse flow)
    res = _live_udp(live_clip, tmp_path, "udp.mp4", mangle=_mangle, imu_wait_s=0.1)
    s, c = res.summary(), res.imu
    assert s["frames_in"] == s["frames_out"] == 90 and s["dropped"] == 0 and s["end"] == "stall"
    assert c.reordered > 5 and c.late > 0 and c.malformed == 1 and c.gaps >= 1
    assert c.received > 600 and c.used < c.received
    said = [r.getMessage() for r in caplog.records if "malformed" in r.getMessage()]
    assert len(said) == 1 and "not,a,sample" in said[0]
    assert _frames(tmp_path / "udp.mp4") == 90
    # the IMU on its own clock (+100 s) mapped by the offset: the path follows the truth as the replay does
    rep = run_live(
        replay_feed(str(live_clip), None), causal_stream(0.25, 3), str(tmp_path / "rep.mp4"), LiveOptions(status=False)
    )
    shift = mpegts_shift(str(Clip.load(live_clip).video_path))
    assert np.allclose(res.t - shift, rep.t, atol=1e-4)
    corr, corr_rep = (qmul(qconj(r.q_real), r.q_virtual) for r in (res, rep))  # (their world frames differ)
    dev = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(corr * corr_rep, axis=1)), 0, 1)))
    assert np.median(dev) < 0.05 and dev.max() < 1.0  # lost / late samples move the path a little only


def test_a_source_that_stops_sending_ends_the_output_after_stall_s(live_clip, tmp_path):
    t0 = time.monotonic()
    res = _live_udp(live_clip, tmp_path, "stall.mp4", frames=40)
    assert res.stats.end == "stall" and time.monotonic() - t0 < 10
    assert res.stats.frames_out == res.stats.frames_in >= 30  # (the decoder's reorder delay holds a few back)
    assert _frames(tmp_path / "stall.mp4") == res.stats.frames_out


def test_the_startup_sync_finds_the_offset_and_tracks_it(live_clip, tmp_path):
    sync = SyncOptions(mode="auto", startup_s=0.8, every_s=0.3, window_s=1.2, search_s=0.1, min_confidence=0.3)
    truth = Clip.load(live_clip).gt().time_offset + mpegts_shift(str(Clip.load(live_clip).video_path)) - SHIFT
    res = _live_udp(live_clip, tmp_path, "sync.mp4", sync=sync, offset=truth + 0.04)  # started 40 ms off
    assert res.sync and abs(res.sync[0][1] - truth) < 0.004
    assert abs(res.offsets[0] - truth) > 0.035 and abs(res.offsets[-1] - truth) < 0.004


@pytest.mark.slow
def test_a_drifting_imu_clock_is_tracked(synthetic_clip, tmp_path):
    clip = synthetic_clip(ClipSpec("pan", 23, VideoConfig(width=192, height=108, fps=60.0, duration_s=6.0)))
    drift = 0.004  # the sender's clock gains 4 ms per second: 24 ms over the clip
    sync = SyncOptions(mode="auto", startup_s=1.0, every_s=0.5, window_s=1.5, search_s=0.25, min_confidence=0.3)
    truth0 = Clip.load(clip).gt().time_offset + mpegts_shift(str(Clip.load(clip).video_path)) - SHIFT
    res = _live_udp(clip, tmp_path, "drift.mp4", sync=sync, offset=truth0, rate=1.0 + drift)
    truth = truth0 - drift * (res.t - res.t[0])  # t_video = (t_imu - shift) / rate: the offset falls with time
    # (here: 2.3 ms off at the end, the offset in use moved by 21.6 ms of the 23.9 ms the clock drifted)
    assert abs(res.offsets[-1] - truth[-1]) < 0.004 and res.offsets[0] - res.offsets[-1] > 0.015
    assert len(res.sync) >= 6


def test_an_imu_that_stops_is_bridged_by_the_flow_for_max_s_then_held(live_clip, tmp_path):
    feed = replay_feed(str(live_clip), None, realtime=True)
    imu = Clip.load(live_clip).imu()
    feed.readers = [imu_replay(imu.slice(imu.t[0], 0.8), feed.buffer, 0.0, 0.0, feed.clock0, True)]
    opts = LiveOptions(status=False, bridge=BridgeOptions(max_s=0.3))
    res = run_live(feed, causal_stream(0.25, 3), str(tmp_path / "held.mp4"), opts)
    assert res.stats.frames_out == 90 and 16 <= res.bridged <= 19  # the frames after 0.8 s: 0.3 s of them bridged
    assert 20 <= res.held <= 26 and res.held + res.bridged == 42  # ... the rest (to 1.5 s) held: 24 here
    assert _frames(tmp_path / "held.mp4") == 90


def test_an_imu_gap_mid_stream_holds_its_frames_and_the_track_goes_on_after_it(live_clip, tmp_path):
    """The log loses 0.5..0.8 s, replayed at its real pace, ``imu_bridge=false``: the frames the IMU does not reach
    in time hold the last orientation (counted), the gap is counted once with its length, every frame comes out,
    and after the gap the real camera moves as the whole log's does (the integral bridged across the gap by the
    rate interpolation, only its level shifted; the flow's bridge: tests/live/test_bridge.py)."""
    imu = Clip.load(live_clip).imu()
    keep = (imu.t < 0.5) | (imu.t > 0.8)
    feed = replay_feed(str(live_clip), None, realtime=True)
    gapped = ImuData(imu.t[keep], imu.gyro[keep], None if imu.accel is None else imu.accel[keep])
    feed.readers = [imu_replay(gapped, feed.buffer, 0.0, 0.0, feed.clock0, True)]
    opts = LiveOptions(status=False, imu_bridge=False)
    res = run_live(feed, causal_stream(0.25, 3), str(tmp_path / "gap.mp4"), opts)
    whole = run_live(
        replay_feed(str(live_clip), None),
        causal_stream(0.25, 3),
        str(tmp_path / "whole.mp4"),
        LiveOptions(status=False),
    )
    assert res.stats.frames_out == 90 and res.imu.gaps == 1 and res.imu.gap_s == pytest.approx(0.3, abs=0.01)
    assert 12 <= res.held <= 19 and whole.held == 0  # ~0.3 s at 60 fps less the IMU wait (20 ms): 17 here
    after = np.flatnonzero(res.t > 0.85)
    rel = [qmul(qconj(r.q_real[after[0]])[None], r.q_real[after]) for r in (res, whole)]
    dev = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(rel[0] * rel[1], axis=1)), 0, 1)))
    assert len(after) > 30 and dev.max() < 1e-3  # (2e-6 deg here)
    # (its level: the rate interpolation misses the roll inside the gap, 16 deg on this clip)
    assert _frames(tmp_path / "gap.mp4") == 90


def test_a_udp_output_carries_every_frame_as_mpeg_ts(live_clip, tmp_path):
    """``out=udp://host:port``: the stabilized stream as MPEG-TS datagrams, each frame sent as it is encoded; a
    receiver on the loopback decodes every frame at the output size."""
    port, got = _port(), {}

    def receive():
        with av.open(f"udp://127.0.0.1:{port}", options={"fifo_size": "1000000"}, timeout=(10.0, 1.5)) as c:
            got["size"] = (c.streams.video[0].codec_context.width, c.streams.video[0].codec_context.height)
            got["n"] = 0
            try:
                for _ in c.decode(video=0):
                    got["n"] += 1
            except av.error.FFmpegError:  # silent for 1.5 s: the stream has ended
                pass

    rx = threading.Thread(target=receive)
    rx.start()
    time.sleep(0.5)  # the receiver listening
    res = run_live(
        replay_feed(str(live_clip), None, realtime=True),
        causal_stream(0.25, 3),
        f"udp://127.0.0.1:{port}",
        LiveOptions(status=False),
        output_size=(160, 90),
    )
    rx.join(20)
    assert res.stats.frames_out == 90 and res.out == f"udp://127.0.0.1:{port}"
    assert got["size"] == (160, 90) and got["n"] == 90


def test_an_rtp_output_carries_every_frame_to_a_receiver_of_its_session_description(live_clip, tmp_path):
    """``out=rtp://host:port``: H.264 over RTP, the parameter sets in band; ``out_sdp`` gets the session
    description, with which a receiver on the loopback decodes every frame at the output size."""
    from fwstab.live.video import rtp_session

    port, got = _port() & ~1, {}
    url = f"rtp://127.0.0.1:{port}"
    mine = tmp_path / "rx.sdp"
    mine.write_text(rtp_session(url))

    def receive():
        opts = {"protocol_whitelist": "file,udp,rtp", "fifo_size": "1000000"}
        with av.open(str(mine), format="sdp", options=opts, timeout=(10.0, 1.5)) as c:
            got["n"] = 0
            try:
                for f in c.decode(video=0):
                    got["n"] += 1
                    got["size"] = (f.width, f.height)
            except av.error.FFmpegError:  # silent for 1.5 s: the stream has ended
                pass

    rx = threading.Thread(target=receive)
    rx.start()
    time.sleep(0.5)  # the receiver listening
    sdp = tmp_path / "out.sdp"
    res = run_live(
        replay_feed(str(live_clip), None, realtime=True),
        causal_stream(0.25, 3),
        url,
        LiveOptions(status=False, out_sdp=str(sdp)),
        output_size=(160, 90),
    )
    rx.join(20)
    assert res.stats.frames_out == 90 and sdp.read_text() == mine.read_text()
    assert f"m=video {port} RTP/AVP 96" in sdp.read_text()
    assert got["size"] == (160, 90) and got["n"] >= 88  # (an RTP receiver may miss the first frames' packets)


def test_an_rtp_stream_described_by_an_sdp_file(live_clip, tmp_path):
    """``source=stream.sdp``: H.264 over RTP (its parameter sets in the description) with the IMU over UDP, both
    at their real pace on the loopback: every frame that arrives is stabilized, the stream's silence ends it."""
    vport, iport = _port() & ~1, _port()  # (RTP on an even port)
    video = str(Clip.load(live_clip).video_path)
    sdp = tmp_path / "stream.sdp"
    sdp.write_text(rtp_sdp(video, f"rtp://127.0.0.1:{vport}"))
    got: dict = {}

    def receive():
        feed = live_feed(str(sdp), f"udp://127.0.0.1:{iport}", lens=_lens(live_clip), stall_s=0.7)
        got["res"] = run_live(feed, causal_stream(0.25, 3), str(tmp_path / "rtp.mp4"), LiveOptions(status=False))

    rx = threading.Thread(target=receive)
    rx.start()
    time.sleep(0.5)
    senders = _senders(live_clip, f"rtp://127.0.0.1:{vport}", iport, time.monotonic() + 0.05)
    for th in senders:
        th.start()
    for th in [*senders, rx]:
        th.join(20)
    s = got["res"].summary()
    assert s["end"] == "stall" and s["frames_out"] == s["frames_in"] >= 85 and s["dropped"] == 0
    assert _frames(tmp_path / "rtp.mp4") == s["frames_out"]
    # the frames on the RTP clock at the recording's rate (its origin is the stream's: sync=auto maps the IMU to it;
    # the first frame's stamp here is 2 frames off, the demuxer's own)
    assert np.allclose(np.diff(got["res"].t)[1:], 1 / 60, atol=1e-4)


def test_a_device_or_stream_that_is_not_there_is_one_error_line(live_clip):
    """A V4L2 device that does not exist, an RTSP server that refuses: an :class:`InputError` naming the source
    (the app prints it as one line), the IMU socket already bound is released (not left to the garbage collector:
    the error's traceback holds the reader while the caller keeps it)."""
    for source, why in (("/dev/video99", "No such file"), (f"rtsp://127.0.0.1:{_port()}/live", "refused")):
        iport = _port()
        with pytest.raises(InputError, match=f"cannot open the video source .*{why}") as err:
            live_feed(source, f"udp://127.0.0.1:{iport}", lens=_lens(live_clip), stall_s=1.0)
        assert err.value.path == source
        _released(iport)


def test_a_source_refused_after_it_opened_releases_the_imu_too(live_clip, tmp_path):
    """A fifo whose video opens but whose readout (``readout=0.1``: beyond a 60 fps frame) is refused: the error
    names it and the IMU socket is released."""
    fifo, iport = tmp_path / "video.fifo", _port()
    os.mkfifo(fifo)
    video = str(Clip.load(live_clip).video_path)

    def send():
        with contextlib.suppress(OSError, av.error.FFmpegError), open(fifo, "wb") as f:  # (its reader went away)
            send_video(video, f, realtime=False)

    tx = threading.Thread(target=send, daemon=True)
    tx.start()
    with pytest.raises(InputError, match=r"readout 0\.1 s is longer than a frame") as err:  # (held, as a caller does)
        live_feed(str(fifo), f"udp://127.0.0.1:{iport}", lens=_lens(live_clip), readout=0.1, stall_s=1.0)
    assert err.value.path == "readout"
    _released(iport)
    tx.join(5)


def _released(port: int) -> None:
    """The UDP port can be bound again within 2 s (the reader that held it closed its socket)."""
    deadline = time.monotonic() + 2.0
    while True:
        try:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.bind(("127.0.0.1", port))
            return
        except OSError:
            assert time.monotonic() < deadline, "the IMU socket was not released"
            time.sleep(0.05)


def _cli(*args, stdin=None, module=("fwstab", "live")):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", *module, "status=false", *args]
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE}
    return subprocess.Popen(cmd, stdin=stdin, env=env, preexec_fn=ctrl_c_default, **pipes)


def test_a_pipe_source_ends_with_its_stream_and_a_pipe_output_carries_the_video(live_clip, tmp_path):
    iport = _port()
    offset = mpegts_shift(str(Clip.load(live_clip).video_path)) - SHIFT
    lens = _lens(live_clip)
    lens_arg = "lens={" + ", ".join(f"{k}: {v}" for k, v in lens.items()) + "}"
    proc = _cli(
        "source=-",
        f"imu=udp://127.0.0.1:{iport}",
        "out=-",
        lens_arg,
        f"time_offset={offset!r}",
        f"readout={Clip.load(live_clip).meta.readout}",
        stdin=subprocess.PIPE,
        module=("fwstab.live",),  # python -m fwstab.live: the same app as fwstab live
    )
    piped: list[bytes] = []  # the video on stdout (read as it comes: the pipe holds only so much)
    drain = threading.Thread(target=lambda: piped.append(proc.stdout.read()))
    drain.start()
    time.sleep(4.0)  # the process up and listening (its imports)
    senders = _senders(live_clip, proc.stdin, iport, time.monotonic() + 0.05)
    for s in senders:
        s.start()
    senders[0].join()
    proc.stdin.close()
    senders[1].join()
    proc.wait(timeout=30)
    drain.join(10)
    out, err = piped[0], proc.stderr.read().decode()  # the messages on stderr
    assert proc.returncode == 0, err
    assert "wrote -: 90 of 90 frames (0 dropped)" in err and "ended: end" in err
    (tmp_path / "piped.ts").write_bytes(out)
    assert _frames(tmp_path / "piped.ts") == 90


def _interrupted(clip, tmp_path, sig):
    out = tmp_path / f"{sig.name}.mp4"
    proc = _cli(f"source={clip}", "realtime=true", f"out={out}")
    deadline = time.monotonic() + 30
    while not list(tmp_path.glob(f".{sig.name}.tmp-*")) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.6)
    proc.send_signal(sig)
    stdout, err = proc.communicate(timeout=30)
    return proc.returncode, stdout.decode(), err.decode(), out


def test_sigint_and_sigterm_finalise_a_playable_output(live_clip, tmp_path):
    for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        rc, stdout, err, out = _interrupted(live_clip, tmp_path, sig)
        assert rc == code, err
        assert f"ended: interrupted ({sig.name})" in stdout
        n = _frames(out)
        assert 5 < n < 90 and f"wrote {out}: {n} of" in stdout
        assert not list(tmp_path.glob(f".{sig.name}.tmp-*"))

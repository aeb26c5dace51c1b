"""Live IMU packets: the line format, the ordering buffer's counts (reordered, late, duplicate, gaps, malformed)
and the UDP reader on the loopback interface."""

from __future__ import annotations

import logging
import socket
import time

import numpy as np
import pytest

from fwstab.geometry.rotations import qconj, qmul
from fwstab.live.imu import ImuBuffer, parse_sample, udp_reader
from fwstab.live.track import LiveTrack
from fwstab.smoothing.causal import CausalStream


def test_a_sample_line_parses_and_bad_ones_say_why():
    assert parse_sample("1.5,0.1,-0.2,0.3") == (1.5, (0.1, -0.2, 0.3), None)
    assert parse_sample(" 2, 0, 0, 1, 0, 0, 9.81\n")[2] == (0.0, 0.0, 9.81)
    for bad, why in [
        ("1,2,3", "3 fields"),
        ("1,a,0,0", "could not convert"),
        ("1,nan,0,0", "non-finite"),
        ("1,500,0,0", "rad/s"),
    ]:
        with pytest.raises(ValueError, match=why):
            parse_sample(bad)


def _feed(buf, times):
    for t in times:
        buf.add(t, (0.1, 0.0, 0.0))


def test_reordered_samples_are_used_in_order_late_and_repeated_ones_dropped():
    buf = ImuBuffer()
    _feed(buf, [0.0, 0.002, 0.006, 0.004, 0.008])  # 0.004 comes after 0.006: reordered, still in time
    ts, _ = buf.take_until(0.005)
    assert list(ts) == [0.0, 0.002, 0.004, 0.006]  # up to the first at or after 0.005
    _feed(buf, [0.003, 0.006, 0.010])  # 0.003: older than what is integrated (late); 0.006 again (duplicate)
    ts, _ = buf.take_until(1.0)
    assert list(ts) == [0.008, 0.010]
    c = buf.counts
    assert (c.received, c.used, c.reordered, c.late, c.duplicate) == (8, 6, 1, 1, 1)


def test_gaps_are_counted_and_bridged_by_the_integrator():
    buf = ImuBuffer()
    t = np.r_[np.arange(40) * 0.002, 0.2 + np.arange(10) * 0.002]  # 40 samples, then 122 ms lost
    for ti in t:
        buf.add(ti, (1.0, 0.0, 0.0))
    track = LiveTrack(buf)
    track.extend_to(1.0)
    assert buf.counts.gaps == 1 and buf.counts.gap_s == pytest.approx(0.2 - 0.078 - 0.002, abs=1e-9)
    # a constant 1 rad/s about x across the gap: the bridged orientation turned by the whole span
    angle = 2 * np.arccos(np.clip(track.q[-1][0], -1, 1))
    assert angle == pytest.approx(t[-1] - t[0], abs=1e-9)


def test_malformed_packets_are_counted_skipped_and_warned_about_once(caplog):
    buf = ImuBuffer(name="udp://test")
    with caplog.at_level(logging.WARNING, logger="fwstab"):
        buf.add_text("t,gx,gy,gz\n0.0,0,0,0")  # a header first: ignored
        buf.add_text("0.002,0,0\n0.004,0,0,0")  # 3 fields: malformed
        buf.add_text("garbage")
        buf.add_text("# a comment\n0.006,1e9,0,0")
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "udp://test: malformed IMU packet" in warnings[0].getMessage()
    assert "3 fields" in warnings[0].getMessage()
    assert (buf.counts.malformed, buf.counts.received) == (3, 5)
    ts, _ = buf.take_until(1.0)
    assert list(ts) == [0.0, 0.004]


def test_the_udp_reader_takes_datagrams_from_the_loopback():
    buf = ImuBuffer(orientation="yXZ")
    reader = udp_reader("udp://127.0.0.1:0", buf)
    reader.start()
    host, port = reader.address
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for i in range(20):
            s.sendto(f"{i * 0.005:.3f},0.5,0.25,0,0,0,9.8".encode(), (host, port))
        s.sendto(b"\xff\xfe", (host, port))
    assert buf.wait_for(19 * 0.005, 2.0)
    time.sleep(0.1)
    reader.stop()
    reader.join(2.0)
    ts, g = buf.take_until(1.0)
    assert len(ts) == 20 and np.allclose(g[0], [-0.25, 0.5, 0.0])  # yXZ: camera = (-imu_y, imu_x, imu_z)
    assert buf.counts.malformed == 1 and buf.closed


def test_a_line_stream_is_read_until_it_ends(tmp_path):
    import os

    from fwstab.live.imu import stream_reader

    r, w = os.pipe()  # a pipe / fifo / serial device: a byte stream of lines
    buf = ImuBuffer()
    reader = stream_reader("pipe", os.fdopen(r, "rb"), buf)
    reader.start()
    with os.fdopen(w, "wb") as f:
        f.write(b"t,gx,gy,gz\n" + b"".join(f"{i * 0.002:.3f},0,0,1\n".encode() for i in range(50)) + b"0.1,x,0,0\n")
    reader.join(2.0)
    ts, g = buf.take_until(10.0)
    assert len(ts) == 50 and np.allclose(g[:, 2], 1.0) and buf.counts.malformed == 1 and buf.closed


def test_the_accelerometer_comes_with_the_gyro_in_camera_axes_zeros_where_a_sample_has_none():
    buf = ImuBuffer("yXZ")
    buf.add(0.0, (0.1, 0.2, 0.3), (1.0, 2.0, 9.8))
    buf.add(0.002, (0.1, 0.2, 0.3))
    ts, g, a = buf.take_until(1.0, accel=True)
    assert list(ts) == [0.0, 0.002] and np.allclose(g[0], [-0.2, 0.1, 0.3]) and np.allclose(g[0], g[1])
    assert np.allclose(a, [[-2.0, 1.0, 9.8], [0.0, 0.0, 0.0]])


def test_a_serial_device_is_read_line_by_line_through_its_url():
    """``imu=serial:///dev/...?baud=`` (a pseudo-terminal standing in for the device: pyserial opens it as it
    opens a USB serial adapter, or the fallback opens it as a file): the samples as the lines arrive."""
    import os
    import pty

    from fwstab.live.feed import open_imu

    master, slave = pty.openpty()
    buf = ImuBuffer()
    reader = open_imu(f"serial://{os.ttyname(slave)}?baud=921600", buf)
    reader.start()
    os.write(master, b"".join(f"{i * 0.001:.3f},0.5,0,-0.25\n".encode() for i in range(30)) + b"0.03,0.5,0\n")
    os.write(master, b"0.031,0.5,0,-0.25\n")
    assert buf.wait_for(0.031, 3.0)
    reader.stop()
    ts, g = buf.take_until(1.0)
    assert len(ts) == 31 and ts[-1] == 0.031 and np.allclose(g, [0.5, 0.0, -0.25])
    assert buf.counts.malformed == 1 and buf.counts.received == 32
    os.close(master)  # the device gone: the reader ends, the feed closed
    reader.join(2.0)
    os.close(slave)
    assert not reader.is_alive() and buf.closed


def _rates(t: np.ndarray) -> np.ndarray:
    return np.stack([3.0 * np.sin(9.0 * t), 2.0 * np.cos(5.0 * t), 1.0 + 0.0 * t], -1)  # rad/s, a wobbling turn


def _run(first_late: bool) -> tuple[np.ndarray, np.ndarray, int]:
    """Frames at 60 fps (10 ms readout) over a 500 Hz log through a live track and the causal path; with
    ``first_late`` the samples after t = 0 arrive only once frame 0 was looked up."""
    ts = np.arange(-0.2, 1.0, 0.002)
    g = _rates(ts)
    buf = ImuBuffer()
    for t, w in zip(ts, g, strict=True):
        if not first_late or t <= 0.0:
            buf.add(t, w)
    tr, path = LiveTrack(buf), CausalStream(0.25, 3)
    rows = np.linspace(0.0, 99.0, 5)
    q_real, q_virtual = [], []
    for k in range(50):
        t0 = 0.02 + k / 60
        if first_late and k == 1:
            for t, w in zip(ts, g, strict=True):
                if t > 0.0:
                    buf.add(t, w)
        tr.extend_to(t0 + 0.01)
        _, q, _, _ = tr.frame(t0, 100, 0.01, rows, 0.0)
        q_real.append(q)
        q_virtual.extend(path.push(np.array([t0]), q[None]))
    q_virtual.extend(path.finish())
    return np.array(q_real), np.array(q_virtual), tr.held


def test_the_streams_first_frame_held_is_a_change_of_world_frame_not_a_jump():
    """The first frame's IMU late (nothing before it to bridge from): it is held, and the track is rotated so
    that it continues from that frame. Every real camera is then the whole log's in one other world frame, and
    the path's corrections are the whole log's (held where it was, frame 0 sits 3.5 deg off the rest and the path
    starts there: 2.7 deg off at frame 1, still 1.4 at frame 11)."""

    r_full, v_full, held_full = _run(False)
    r_late, v_late, held_late = _run(True)
    assert held_full == 0 and held_late == 1
    C = qmul(r_late, qconj(r_full))  # (50, 4): the world-frame change, one for all frames
    assert np.allclose(np.abs(np.sum(C * C[:1], -1)), 1.0, atol=1e-12)
    assert 2 * np.degrees(np.arccos(min(1.0, abs(C[0, 0])))) > 1.0  # (held 25 ms at up to 3.7 rad/s)
    corr_full, corr_late = qmul(qconj(r_full), v_full), qmul(qconj(r_late), v_late)
    dev = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(corr_full * corr_late, -1)), 0, 1)))
    assert dev.max() < 1e-4

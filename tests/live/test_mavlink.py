"""IMU samples from MAVLink (pymavlink, the ``live`` extra): HIGHRES_IMU and SCALED_IMU in SI units, RAW_IMU
skipped without its scale (one warning)."""

from __future__ import annotations

import logging
import socket
import time

import numpy as np
import pytest

from fwstab.live.imu import ImuBuffer

mavutil = pytest.importorskip("pymavlink.mavutil", reason="pymavlink is not installed (pip install 'fwstab[live]')")


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_highres_and_scaled_imu_messages_become_samples(caplog):
    from fwstab.live.mavlink import mavlink_reader

    port = _port()
    buf = ImuBuffer(name="mav")
    reader = mavlink_reader(f"mavlink:udpin:127.0.0.1:{port}", buf)
    reader.start()
    mav = mavutil.mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s, caplog.at_level(logging.WARNING, logger="fwstab"):
        for i in range(5):
            t_us = 1_000_000 + i * 2000
            m = mav.highres_imu_encode(t_us, 0.0, 0.0, 9.8, 0.1 * i, -0.2, 0.3, 0, 0, 0, 0, 0, 0, 0, 0)
            s.sendto(m.pack(mav), ("127.0.0.1", port))
        m = mav.scaled_imu_encode(1020, 0, 0, 1000, 500, -250, 0, 0, 0, 0)  # ms, mG, mrad/s
        s.sendto(m.pack(mav), ("127.0.0.1", port))
        for _ in range(2):
            s.sendto(mav.raw_imu_encode(1_030_000, 1, 2, 3, 4, 5, 6, 0, 0, 0).pack(mav), ("127.0.0.1", port))
        assert buf.wait_for(1.02, 3.0)
        time.sleep(0.2)
    reader.stop()
    reader.join(2.0)
    ts, g = buf.take_until(10.0)
    assert np.allclose(ts, [1.0, 1.002, 1.004, 1.006, 1.008, 1.02])
    assert np.allclose(g[4], [0.4, -0.2, 0.3]) and np.allclose(g[5], [0.5, -0.25, 0.0])
    said = [r.getMessage() for r in caplog.records if "RAW_IMU" in r.getMessage()]
    assert len(said) == 1 and "raw_gyro_scale" in said[0]


def _highres(mav, t_us, gx):
    return mav.highres_imu_encode(t_us, 0.0, 0.0, 9.8, gx, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0).pack(mav)


def test_a_broken_mavlink_packet_is_counted_skipped_and_warned_about_once(caplog):
    """A HIGHRES_IMU with its CRC broken and a datagram of bytes that are no MAVLink: two malformed packets, one
    warning naming the first's problem; the good samples around them are used."""
    from fwstab.live.mavlink import mavlink_reader

    port = _port()
    buf = ImuBuffer(name="mav")
    reader = mavlink_reader(f"mavlink:udpin:127.0.0.1:{port}", buf)
    reader.start()
    mav = mavutil.mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    broken = bytearray(_highres(mav, 1_002_000, 0.2))
    broken[-1] ^= 0xFF
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s, caplog.at_level(logging.WARNING, logger="fwstab"):
        packets = (_highres(mav, 1_000_000, 0.1), bytes(broken), b"not mavlink at all", _highres(mav, 1_004_000, 0.3))
        for data in packets:
            s.sendto(data, ("127.0.0.1", port))
        assert buf.wait_for(1.004, 3.0)
        time.sleep(0.2)
    reader.stop()
    reader.join(2.0)
    ts, g = buf.take_until(10.0)
    assert np.allclose(ts, [1.0, 1.004]) and np.allclose(g[:, 0], [0.1, 0.3])
    assert (buf.counts.malformed, buf.counts.received) == (2, 4)
    said = [r.getMessage() for r in caplog.records if "malformed" in r.getMessage()]
    assert len(said) == 1 and "mav: malformed IMU packet skipped" in said[0] and "CRC" in said[0]


def test_raw_imu_is_used_with_the_configured_scales():
    """``mavlink.raw_gyro_scale`` / ``raw_accel_scale`` (conf/live.yaml's keys, as the app passes them to
    :func:`~fwstab.live.feed.open_imu`) scale RAW_IMU's sensor units into rad/s and m/s^2."""
    from fwstab.live.feed import open_imu

    port = _port()
    buf = ImuBuffer(name="mav")
    keys = {"imu_id": 0, "raw_gyro_scale": 0.001, "raw_accel_scale": 0.01}
    reader = open_imu(f"mavlink:udpin:127.0.0.1:{port}", buf, keys)
    reader.start()
    mav = mavutil.mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for i in range(3):
            m = mav.raw_imu_encode(2_000_000 + i * 1000, 10, 20, 981, 100 * i, -50, 25, 0, 0, 0)
            s.sendto(m.pack(mav), ("127.0.0.1", port))
        assert buf.wait_for(2.002, 3.0)
    reader.stop()
    reader.join(2.0)
    ts, g, a = buf.take_until(10.0, accel=True)
    assert np.allclose(ts, [2.0, 2.001, 2.002])
    assert np.allclose(g, [[0.0, -0.05, 0.025], [0.1, -0.05, 0.025], [0.2, -0.05, 0.025]])
    assert np.allclose(a[0], [0.1, 0.2, 9.81])

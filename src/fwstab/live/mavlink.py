"""IMU samples from a MAVLink stream (``imu=mavlink:<connection>``), through pymavlink (the ``live`` extra).

``<connection>`` is pymavlink's: ``udpin:0.0.0.0:14550``, ``tcp:host:port``, ``/dev/ttyACM0,921600``. The
messages read: ``HIGHRES_IMU`` (``time_usec``; rad/s, m/s^2), ``SCALED_IMU`` / ``SCALED_IMU2`` /
``SCALED_IMU3`` (``time_boot_ms``; mrad/s, mG) and ``RAW_IMU`` (``time_usec``; sensor units: scaled by
``raw_gyro_scale`` rad/s and ``raw_accel_scale`` m/s^2 per unit, without which they are skipped with one
warning). Only the first ``imu_id`` (``id`` field; SCALED_IMU2/3 count as 1/2) is used. Times are the
autopilot's clock, as every live IMU's (the offset maps them, :mod:`fwstab.live.sync`). A packet pymavlink
cannot parse (a bad CRC, a bad prefix or length: its ``BAD_DATA``) is a malformed packet: counted, skipped,
named in one warning (:meth:`~fwstab.live.imu.ImuBuffer.malformed`).
"""

from __future__ import annotations

import logging
import threading

from fwstab.errors import InputError
from fwstab.live.imu import ImuBuffer, Reader

log = logging.getLogger(__name__)

TYPES = ["HIGHRES_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3", "RAW_IMU"]
_G = 9.80665


def sample(msg, raw_gyro_scale: float | None = None, raw_accel_scale: float | None = None):
    """``(imu id, t s, gyro rad/s, accel m/s^2)`` of one message, or None (RAW_IMU without its scales)."""
    kind = msg.get_type()
    fields = msg.get_fieldnames()  # (``msg.id`` is the message's own id unless the dialect has an ``id`` field)
    field_id = int(msg.id) if "id" in fields else None
    if kind == "HIGHRES_IMU":
        g, a = (msg.xgyro, msg.ygyro, msg.zgyro), (msg.xacc, msg.yacc, msg.zacc)
        return field_id or 0, msg.time_usec * 1e-6, g, a
    if kind.startswith("SCALED_IMU"):
        ident = {"SCALED_IMU": 0, "SCALED_IMU2": 1, "SCALED_IMU3": 2}[kind]
        g = (msg.xgyro * 1e-3, msg.ygyro * 1e-3, msg.zgyro * 1e-3)
        a = (msg.xacc * 1e-3 * _G, msg.yacc * 1e-3 * _G, msg.zacc * 1e-3 * _G)
        return ident if field_id is None else field_id, msg.time_boot_ms * 1e-3, g, a
    if kind == "RAW_IMU":
        if raw_gyro_scale is None:
            return None
        s, sa = float(raw_gyro_scale), float(raw_accel_scale or 0.0)
        g = (msg.xgyro * s, msg.ygyro * s, msg.zgyro * s)
        a = (msg.xacc * sa, msg.yacc * sa, msg.zacc * sa) if raw_accel_scale else None
        return field_id or 0, msg.time_usec * 1e-6, g, a
    return None


def mavlink_reader(
    spec: str,
    buffer: ImuBuffer,
    imu_id: int = 0,
    raw_gyro_scale: float | None = None,
    raw_accel_scale: float | None = None,
) -> Reader:
    """A reader thread of ``mavlink:<connection>`` into ``buffer`` (module docstring)."""
    try:
        from pymavlink import mavutil
    except ImportError:
        raise InputError(spec, "MAVLink input needs pymavlink: pip install 'fwstab[live]'") from None
    conn_str = spec.split(":", 1)[1]
    try:
        conn = mavutil.mavlink_connection(conn_str)
    except Exception as err:  # pymavlink raises several kinds
        raise InputError(spec, f"cannot open the MAVLink connection ({err})") from None

    def run(stop: threading.Event) -> None:
        said = False
        try:
            while not stop.is_set():
                msg = conn.recv_match(type=[*TYPES, "BAD_DATA"], blocking=True, timeout=0.1)
                if msg is None:
                    continue
                if msg.get_type() == "BAD_DATA":
                    buffer.malformed(f"a MAVLink packet that does not parse: {getattr(msg, 'reason', '?')}")
                    continue
                got = sample(msg, raw_gyro_scale, raw_accel_scale)
                if got is None:
                    if not said:
                        said = True
                        log.warning(f"{spec}: RAW_IMU skipped: pass mavlink.raw_gyro_scale= (rad/s per unit) to use it")
                    continue
                ident, t, g, a = got
                if ident == imu_id:
                    buffer.add(t, g, a)
        finally:
            conn.close()

    return Reader(f"imu {spec}", buffer, run, close=conn.close)

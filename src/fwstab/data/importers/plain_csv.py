"""The ``csv`` format: a user's plain table ``t,gx,gy,gz[,ax,ay,az]`` in stated units, with an optional
frame-times table ``frame,t_start`` (e.g. a phone's camera log).

The table is parsed by the FWStab-log reader (:mod:`fwstab.io.fwstab_log`) with unit factors as scales, so
the two share one validation (header or ``columns``, NaN, order, duplicates); a ``.gcsv`` is refused here
(``format gcsv`` reads its header). No orientation or camera is known for such a table: ``"XYZ"`` unless
``orientation=`` says otherwise, and a ``lens`` is required.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fwstab.data.importers.core import FormatLog, PathLike, need_path
from fwstab.errors import InputError
from fwstab.imu.data import ImuData
from fwstab.io.frames import FrameTimes
from fwstab.io.safety import read_text

GYRO_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
ACCEL_UNITS = {"m/s^2": 1.0 / 9.80665, "m/s2": 1.0 / 9.80665, "g": 1.0}  # -> g (fwstab_log's ascale unit)
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def read_plain_csv(
    path: PathLike,
    gyro_unit: str = "rad/s",
    accel_unit: str = "m/s^2",
    time_unit: str = "s",
    columns: Sequence[str] | None = None,
    delimiter: str | None = None,
) -> ImuData:
    """A user's table ``t,gx,gy,gz[,ax,ay,az]`` (header row optional; ``columns`` for headerless files,
    ``"-"`` skips a column) in the stated units -> SI :class:`ImuData` (raw axes)."""
    from fwstab.io import fwstab_log as fl

    for name, v, table in (
        ("gyro_unit", gyro_unit, GYRO_UNITS),
        ("accel_unit", accel_unit, ACCEL_UNITS),
        ("time_unit", time_unit, TIME_UNITS),
    ):
        if v not in table:
            raise InputError(path, f"{name} must be one of {', '.join(table)}, got {v!r}")
    log = fl.read_fwstab_log(
        path,
        columns=tuple(columns) if columns is not None else fl.DEFAULT_COLUMNS,
        tscale=TIME_UNITS[time_unit],
        gscale=GYRO_UNITS[gyro_unit],
        ascale=ACCEL_UNITS[accel_unit],
        orientation="XYZ",
        delimiter=delimiter,
    )
    if log.metadata.get("format") == "gcsv":
        raise InputError(path, "this is a Gyroflow .gcsv: import it with format gcsv")
    return log.imu


def read_frame_times_csv(path: PathLike, time_unit: str = "s") -> FrameTimes:
    """Frame start times from a table ``frame,t_start`` (header row optional; other columns ignored), in
    ``time_unit``, on the IMU log's clock."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "frame-times file not found")
    if time_unit not in TIME_UNITS:
        raise InputError(path, f"time_unit must be one of {', '.join(TIME_UNITS)}, got {time_unit!r}")
    lines = [ln for ln in read_text(path).splitlines() if ln.strip()]
    if lines and not lines[0].split(",")[0].strip().lstrip("-").replace(".", "", 1).isdigit():
        lines = lines[1:]
    try:
        rows = np.array([[float(x) for x in ln.split(",")[:2]] for ln in lines], dtype=np.float64)
    except ValueError as err:
        raise InputError(path, f"unparsable frame-times row ({err})") from None
    if rows.size == 0:
        raise InputError(path, "frame-times file is empty")
    if not np.array_equal(rows[:, 0], np.arange(len(rows))):
        raise InputError(path, "the first column must be the frame index 0, 1, 2, ...")
    t = rows[:, 1] * TIME_UNITS[time_unit]
    if (np.diff(t) <= 0).any():
        raise InputError(path, f"frame times are not increasing at frame {int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1}")
    return FrameTimes(t)


def load_csv(
    imu: PathLike,
    *,
    gyro_unit: str = "rad/s",
    accel_unit: str = "m/s^2",
    time_unit: str = "s",
    columns: Sequence[str] | None = None,
    frames: PathLike | None = None,
) -> FormatLog:
    """A plain IMU table (:func:`read_plain_csv`) and, with ``frames``, its frame times
    (:func:`read_frame_times_csv`, which must count the video's frames)."""
    need_path(imu, "imu", "csv")
    path = Path(imu)
    data = read_plain_csv(path, gyro_unit, accel_unit, time_unit, columns)
    return FormatLog(
        "csv",
        data,
        path,
        frame_times=read_frame_times_csv(frames, time_unit) if frames is not None else None,
        frames_file=Path(frames) if frames is not None else None,
        extra={"units": {"gyro": gyro_unit, "accel": accel_unit, "time": time_unit}},
    )

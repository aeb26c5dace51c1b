"""The paper's raw IMU log (FWStab dataset: Walksnail Avatar Pro camera, 500 Hz six-axis IMU).

What the paper says (section 2, "data preprocessing"): the IMU log holds *raw* counts and the log itself
specifies the scale factors — gyroscope 0.00053263221 (to rad/s), accelerometer 0.00012207031 (to g, then
m/s^2); samples carry timestamps on the clock shared with the video; the channels are ``gx, gy, gz, ax, ay,
az``. Those two numbers are exactly Gyroflow's ``.gcsv`` scales for a 16-bit IMU at +-1000 deg/s
(``1000 * pi / 180 / 2**15``) and +-4 g (``4 / 2**15 = 1 / 8192``), the example in the gcsv specification,
and the Walksnail Avatar records its gyro log for Gyroflow.

**Assumption** (the dataset is not public; choose otherwise with the arguments):

1. A file that starts with ``GYROFLOW IMU LOG`` / ``CAMERA IMU LOG`` *is* a ``.gcsv``: it is read by
   :func:`fwstab.io.gcsv.read_gcsv`, the file's own ``tscale/gscale/ascale`` winning, the paper's factors
   filling any that are missing.
2. Anything else is a plain delimited table of counts, one sample per row, columns
   ``t, gx, gy, gz, ax, ay, az`` by default (``columns`` renames/reorders them; ``"-"`` skips a column),
   with an optional header row naming them (``t``/``time``/``timestamp``, ``gx`` or ``gyro_x``, ...).
   ``t * tscale`` is seconds (default ``tscale = 0.001``, i.e. milliseconds, the gcsv default); gyro counts
   times ``gscale`` (default 0.00053263221) are rad/s; accelerometer counts times ``ascale`` (default
   1/8192 g) times 9.80665 are m/s^2.

Samples stay in the raw IMU axes; ``orientation`` (default ``"yXZ"``, the paper's rig, SPEC 2) records the
IMU-to-camera mapping.
"""

from __future__ import annotations

import io
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fwstab.errors import InputError
from fwstab.imu.data import ImuData
from fwstab.io.atomic import atomic_file
from fwstab.io.gcsv import HEADER_LINES, G, check_orientation, read_gcsv
from fwstab.io.safety import loadtxt_problem, unreadable

GYRO_SCALE = 0.00053263221  # rad/s per LSB (+-1000 deg/s, 16 bit)
ACCEL_SCALE = 1.0 / 8192.0  # g per LSB (+-4 g, 16 bit); the paper prints it rounded, 0.00012207031
TIME_SCALE = 0.001  # s per time unit (ms)
DEFAULT_COLUMNS = ("t", "gx", "gy", "gz", "ax", "ay", "az")
PAPER_ORIENTATION = "yXZ"

_ALIASES = {
    "t": "t",
    "time": "t",
    "timestamp": "t",
    "ts": "t",
    "gx": "gx",
    "gy": "gy",
    "gz": "gz",
    "ax": "ax",
    "ay": "ay",
    "az": "az",
    "gyro_x": "gx",
    "gyro_y": "gy",
    "gyro_z": "gz",
    "acc_x": "ax",
    "acc_y": "ay",
    "acc_z": "az",
    "accel_x": "ax",
    "accel_y": "ay",
    "accel_z": "az",
    "wx": "gx",
    "wy": "gy",
    "wz": "gz",
}


@dataclass(frozen=True)
class FwstabLog:
    imu: ImuData  # SI, raw IMU axes
    orientation: str
    readout: float | None  # s, when the log states it (gcsv)
    metadata: dict[str, Any] = field(default_factory=dict)


def _header_alias(name: str) -> str:
    """Column role of a header name: ``gx``, ``gyro_x``, and with a unit suffix ``t_s``, ``gx_rad_s``,
    ``t[ms]``; ``-`` when unknown."""
    n = name.strip().lower()
    if n in _ALIASES:
        return _ALIASES[n]
    for sep in ("[", "(", " "):
        n = n.split(sep)[0]
    if n in _ALIASES:
        return _ALIASES[n]
    parts = n.split("_")
    for k in (2, 1):
        if "_".join(parts[:k]) in _ALIASES:
            return _ALIASES["_".join(parts[:k])]
    return "-"


def _split(line: str, delimiter: str | None) -> list[str]:
    if delimiter is None:
        return [c for c in re.split(r"[,;\s]+", line.strip()) if c]
    return [c.strip() for c in line.split(delimiter)]


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def read_fwstab_log(
    path: str | os.PathLike[str],
    columns: Sequence[str] = DEFAULT_COLUMNS,
    tscale: float = TIME_SCALE,
    gscale: float = GYRO_SCALE,
    ascale: float = ACCEL_SCALE,
    orientation: str = PAPER_ORIENTATION,
    delimiter: str | None = None,
) -> FwstabLog:
    """Read a raw FWStab IMU log (see the module docstring for the assumed layout)."""
    path = Path(path)
    check_orientation(path, orientation)
    for name, v in (("tscale", tscale), ("gscale", gscale), ("ascale", ascale)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(path, f"{name} must be a positive number, got {v!r}")
    if not path.is_file():
        raise InputError(path, "IMU log not found")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise unreadable(path, err, "IMU log") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(path, "IMU log is empty")
    if lines[0].strip() in HEADER_LINES:
        log = read_gcsv(path, default_scales={"tscale": tscale, "gscale": gscale, "ascale": ascale})
        return FwstabLog(log.imu, log.orientation or orientation, log.readout, {"format": "gcsv", **log.metadata})

    first = _split(lines[0], delimiter)
    cols = [str(c).strip().lower() for c in columns]
    body = lines
    if not all(_is_number(c) for c in first):
        if tuple(columns) == tuple(DEFAULT_COLUMNS):  # no explicit layout: the header names the columns
            cols = [_header_alias(c) for c in first]
        body = lines[1:]
        if not body:
            raise InputError(path, "IMU log has a header but no samples")
    for need in ("t", "gx", "gy", "gz"):
        if cols.count(need) != 1:
            raise InputError(path, f"column {need!r} must appear exactly once (columns: {','.join(cols)})")
    acc_cols = [c for c in ("ax", "ay", "az") if c in cols]
    if acc_cols and len(acc_cols) != 3:
        raise InputError(path, f"accelerometer needs all of ax, ay, az (got {','.join(acc_cols)})")
    sep = delimiter if delimiter is not None else ("," if "," in body[0] else None)
    try:
        data = np.loadtxt(io.StringIO("\n".join(body)), delimiter=sep, ndmin=2, dtype=np.float64)
    except ValueError as err:
        raise InputError(path, f"unparsable sample row ({loadtxt_problem(err)})") from None
    if data.shape[1] != len(cols):
        raise InputError(path, f"rows have {data.shape[1]} columns, expected {len(cols)} ({','.join(cols)})")
    ix = {c: i for i, c in enumerate(cols) if c != "-"}
    t = data[:, ix["t"]] * tscale
    gyro = data[:, [ix["gx"], ix["gy"], ix["gz"]]] * gscale
    accel = data[:, [ix["ax"], ix["ay"], ix["az"]]] * (ascale * G) if acc_cols else None
    imu = ImuData(t, gyro, accel).validate(path)
    meta = {"format": "table", "columns": cols, "tscale": tscale, "gscale": gscale, "ascale": ascale}
    return FwstabLog(imu, orientation, None, meta)


def write_fwstab_log(
    path: str | os.PathLike[str],
    imu: ImuData,
    tscale: float = TIME_SCALE,
    gscale: float = GYRO_SCALE,
    ascale: float = ACCEL_SCALE,
    header: bool = True,
) -> Path:
    """Write ``imu`` (SI) as a table of integer counts in the default column order (for tests and export)."""
    path = Path(path)
    cols = [np.round(imu.t / tscale), np.round(imu.gyro / gscale)]
    names = ["t", "gx", "gy", "gz"]
    if imu.accel is not None:
        cols.append(np.round(imu.accel / G / ascale))
        names += ["ax", "ay", "az"]
    arr = np.column_stack([c if c.ndim == 2 else c[:, None] for c in cols])
    buf = io.StringIO()
    np.savetxt(buf, arr, delimiter=",", fmt="%d", header=",".join(names) if header else "", comments="")
    with atomic_file(path) as tmp:
        tmp.write_text(buf.getvalue())
    return path

"""Gyroflow ``.gcsv`` IMU logs: reader and writer (SPEC 3; docs.gyroflow.xyz "GCSV format", version 1.3).

Layout::

    GYROFLOW IMU LOG            (or CAMERA IMU LOG)
    version,1.3
    id,<logger id>
    orientation,YxZ             IMU-to-camera axis string (fwstab.imu.axes)
    <key>,<value>               optional: vendor, note, fwversion, timestamp, videofilename, lensprofile,
                                lens_info, frame_readout_time (ms), frame_readout_direction (0 = top->bottom)
    tscale,0.001                seconds per t unit (required: without it the units are unknown)
    gscale,0.00053263221        rad/s per gyro unit (required)
    ascale,0.00012207031        g per accelerometer unit (required when there are accelerometer columns)
    t,gx,gy,gz[,ax,ay,az[,mx,my,mz]]
    <rows>                      integer counts (recommended) or floats

The reader returns samples in SI units (s, rad/s, m/s^2 with g = 9.80665) in the **raw IMU axes**, plus the
file's orientation string: ``imu.oriented(log.orientation)`` gives camera axes. The string is taken verbatim,
i.e. its positions are read as the camera axes X, Y, Z of SPEC 2 (the convention SPEC 2 calls "as in
Gyroflow"). Timestamps are ``t * tscale`` on the logger's clock (for a camera, ideally the video clock).

Only top-to-bottom rolling-shutter readout is supported (SPEC 2); a ``frame_readout_direction`` other than 0
is refused. Magnetometer columns are read (gauss * mscale) into ``GcsvLog.mag`` but not used elsewhere.
"""

from __future__ import annotations

import io
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fwstab.errors import InputError
from fwstab.imu.axes import parse_orientation
from fwstab.imu.data import ImuData
from fwstab.io.atomic import atomic_file
from fwstab.io.safety import loadtxt_problem, unreadable

G = 9.80665  # m/s^2 per g
HEADER_LINES = ("GYROFLOW IMU LOG", "CAMERA IMU LOG")
_COLS = ("t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz")


@dataclass(frozen=True)
class GcsvLog:
    """A parsed ``.gcsv``: SI samples in raw IMU axes, the orientation string, the readout (s, ``None`` when
    the file does not say) and every header ``key,value`` as strings in ``metadata``."""

    imu: ImuData
    orientation: str | None  # None: the header has no orientation line (unknown)
    readout: float | None
    metadata: dict[str, str] = field(default_factory=dict)
    mag: np.ndarray | None = None  # (N, 3) gauss, raw axes
    path: Path | None = None


def check_orientation(path: str | os.PathLike[str] | None, s: str) -> str:
    """``s`` if it is a valid orientation string, else :class:`InputError` naming ``path``."""
    try:
        parse_orientation(s)
    except ValueError as err:
        raise InputError(path, str(err)) from None
    return s


def _scale(path: Path, meta: dict[str, str], key: str, default: float | None) -> float:
    if key not in meta:
        if default is None:
            raise InputError(path, f"no '{key}' line in the header (units per raw count)")
        return default
    try:
        v = float(meta[key])
    except ValueError:
        raise InputError(path, f"{key} must be a number, got {meta[key]!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise InputError(path, f"{key} must be a positive number, got {meta[key]!r}")
    return v


def read_gcsv(
    path: str | os.PathLike[str],
    orientation: str | None = None,
    default_scales: dict[str, float] | None = None,
) -> GcsvLog:
    """Read and validate a ``.gcsv``. ``orientation`` overrides the file's (without either it is None: unknown);
    ``default_scales`` (e.g. ``{"gscale": ..., "ascale": ...}``) fills scale lines the file lacks."""
    dflt = dict(default_scales or {})
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "IMU log not found")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise unreadable(path, err, "IMU log") from None
    lines = text.splitlines()
    if not lines or not text.strip():
        raise InputError(path, "IMU log is empty")
    if lines[0].strip() not in HEADER_LINES:
        raise InputError(
            path,
            f"not a .gcsv: the first line must be 'GYROFLOW IMU LOG' or 'CAMERA IMU LOG', got {lines[0][:40]!r}",
        )
    meta: dict[str, str] = {}
    cols: list[str] | None = None
    data_start = len(lines)
    for i, line in enumerate(lines[1:], start=1):
        parts = [c.strip() for c in line.split(",")]
        if not line.strip():
            continue
        if parts[0] in ("t", "time"):
            cols = ["t", *parts[1:]]
            data_start = i + 1
            break
        if len(parts) >= 2:
            meta[parts[0]] = ",".join(parts[1:])
        else:
            raise InputError(path, f"line {i + 1}: expected 'key,value' in the header, got {line[:40]!r}")
    if cols is None:
        raise InputError(path, "no column header line 't,gx,gy,gz[,ax,ay,az]' found")
    if tuple(cols) not in (_COLS[:4], _COLS[:7], _COLS[:10]):
        raise InputError(path, f"column header must be t,gx,gy,gz[,ax,ay,az[,mx,my,mz]], got {','.join(cols)!r}")
    body = "\n".join(lines[data_start:])
    if not body.strip():
        raise InputError(path, "IMU log has a header but no samples")
    try:
        data = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2, dtype=np.float64)
    except ValueError as err:
        raise InputError(
            path, f"unparsable sample row (rows start at line {data_start + 1}): {loadtxt_problem(err)}"
        ) from None
    if data.shape[1] != len(cols):
        raise InputError(path, f"sample rows have {data.shape[1]} columns, the header has {len(cols)}")
    orient = orientation if orientation is not None else meta.get("orientation")
    if orient is not None:  # a header without one: unknown (the stabilizer's sync searches the 24 orientations)
        check_orientation(path, orient)
    # no default: a log without it was read as ms and stabilized as a 0.5 Hz IMU
    tscale = _scale(path, meta, "tscale", dflt.get("tscale"))
    gscale = _scale(path, meta, "gscale", dflt.get("gscale"))
    t = data[:, 0] * tscale
    gyro = data[:, 1:4] * gscale
    accel = None
    if len(cols) >= 7:
        accel = data[:, 4:7] * (_scale(path, meta, "ascale", dflt.get("ascale")) * G)
    mag = data[:, 7:10] * _scale(path, meta, "mscale", dflt.get("mscale", 1.0)) if len(cols) == 10 else None
    imu = ImuData(t, gyro, accel).validate(path)
    readout = None
    if "frame_readout_time" in meta:
        try:
            ro_ms = float(meta["frame_readout_time"])
        except ValueError:
            raise InputError(
                path, f"frame_readout_time must be a number (ms), got {meta['frame_readout_time']!r}"
            ) from None
        if not math.isfinite(ro_ms) or ro_ms < 0:
            raise InputError(path, f"frame_readout_time must be >= 0 ms, got {meta['frame_readout_time']!r}")
        readout = ro_ms / 1000.0
    direction = meta.get("frame_readout_direction", "0").strip()  # checked with or without a readout line
    if direction != "0":
        raise InputError(path, f"frame_readout_direction {direction}: only 0 (top to bottom) is supported")
    return GcsvLog(imu=imu, orientation=orient, readout=readout, metadata=meta, mag=mag, path=path)


def write_gcsv(
    path: str | os.PathLike[str],
    imu: ImuData,
    orientation: str,
    *,
    id: str = "fwstab",
    vendor: str | None = None,
    readout: float | None = None,
    tscale: float = 1e-6,
    gscale: float | None = None,
    ascale: float | None = None,
    extra: dict[str, Any] | None = None,
    header: str = "GYROFLOW IMU LOG",
) -> Path:
    """Write ``imu`` (SI, raw axes) as a ``.gcsv`` (atomically).

    ``gscale`` (rad/s per count) / ``ascale`` (g per count) given: samples are written as rounded integer
    counts (the format's recommendation; quantization error <= half a count). Not given: floats in rad/s and
    g with scale 1. Time is written as ``t / tscale`` (integers when that is exact, default microseconds).
    ``readout`` is seconds (written as ``frame_readout_time`` in ms).
    """
    path = Path(path)
    check_orientation(path, orientation)
    if header not in HEADER_LINES:
        raise ValueError(f"header must be one of {HEADER_LINES}")
    imu.validate(path)
    lines = [header, "version,1.3", f"id,{id}", f"orientation,{orientation}"]
    if vendor:
        lines.append(f"vendor,{vendor}")
    for k, v in (extra or {}).items():
        if k in ("version", "id", "orientation", "vendor", "tscale", "gscale", "ascale", "t"):
            raise ValueError(f"extra header key {k!r} is reserved")
        lines.append(f"{k},{v}")
    if readout is not None:
        lines += [f"frame_readout_time,{float(readout) * 1000.0:.6g}", "frame_readout_direction,0"]
    lines.append(f"tscale,{tscale:.12g}")
    lines.append(f"gscale,{(gscale or 1.0):.12g}")
    if imu.accel is not None:
        lines.append(f"ascale,{(ascale or 1.0):.12g}")
    lines.append("t,gx,gy,gz" + (",ax,ay,az" if imu.accel is not None else ""))

    t = imu.t / tscale
    t_int = np.allclose(t, np.round(t), rtol=0, atol=1e-6)
    cols = [np.round(t) if t_int else t]
    fmts = ["%d" if t_int else "%.15g"]
    g = imu.gyro / gscale if gscale else imu.gyro
    cols += [np.round(g) if gscale else g]
    fmts += ["%d" if gscale else "%.10g"] * 3
    if imu.accel is not None:
        a = imu.accel / G / ascale if ascale else imu.accel / G
        cols += [np.round(a) if ascale else a]
        fmts += ["%d" if ascale else "%.10g"] * 3
    arr = np.column_stack([c if c.ndim == 2 else c[:, None] for c in cols])
    buf = io.StringIO()
    np.savetxt(buf, arr, delimiter=",", fmt=fmts)
    with atomic_file(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n" + buf.getvalue())
    return path

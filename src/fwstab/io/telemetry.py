"""IMU data that ``telemetry-parser`` reads (GoPro GPMF, Sony, Insta360, DJI, Betaflight blackbox, ...).

``telemetry_parser.Parser(path).normalized_imu()`` returns one dict per row with ``timestamp_ms``, ``gyro``
(deg/s), ``accl`` (m/s^2) and ``magn``; any of them may be ``None``. What it does, read from its source
(AdrianEddy/telemetry-parser, ``src/util.rs: normalized_imu``) and checked on ``karma.mp4``:

- **Axes.** Each camera's samples are passed through the orientation tag the camera's parser attaches
  (GoPro: from the ``MTRX``/``ORIN``/``ORIO`` metadata or a per-model table; none for the HERO5, so its
  samples come out in the GPMF stream's own order). So the normalized output is in the *camera
  vendor's/Gyroflow's* IMU frame, not in SPEC 2's camera frame: an orientation string is still needed.
  For the GoPro HERO5 Black (``karma.mp4``) the GPMF order is (z, x, y) = (up, right, forward) — labelled so
  in the stream ("Gyroscope (z,x,y)", "Accelerometer (up/down, right/left, forward/back)") and confirmed by
  the data: component 0 carries gravity (+9.7 m/s^2 when level) and the drone's yaw (pans correlate with it
  at r = 0.99 with the horizontal optical flow). Hence camera = (right, down, forward) = (+c1, -c0, +c2),
  orientation ``"YxZ"`` (:data:`KNOWN_ORIENTATIONS`). The X/Z signs rest on the stream labels: the gimbal
  keeps residual pitch/roll below what optical flow resolves in that clip.
- **Accelerometer timing.** Gyro and accelerometer samples of one metadata chunk share rows *by index*: row
  ``j`` of a chunk holds gyro sample ``j`` and accelerometer sample ``j`` with the gyro's timestamp. When the
  accelerometer is slower (GoPro HERO5: ~199 Hz vs ~398 Hz gyro) its samples fill only the first rows of each
  chunk and the rows' timestamps are wrong for it. :func:`read_telemetry` rebuilds the accelerometer times
  per chunk (uniform over the chunk's time span), then interpolates the accelerometer linearly onto the gyro
  timestamps. Where rates match every row has both and nothing is resampled.
- **Time.** ``timestamp_ms`` starts at 0; for GoPro they are uniform (average sample period, from the chunks'
  ``TICK`` times). The offset to the video clock is left to the sync step (``time_offset`` = 0 at import).

Units returned: seconds, rad/s, m/s^2 (``ImuData``), raw (normalized-output) axes.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fwstab.errors import InputError
from fwstab.imu.data import ImuData

#: Orientation strings (SPEC 2 convention) for telemetry-parser's normalized output, by ``camera model``
#: prefix. Only what was measured is listed (see the module docstring).
KNOWN_ORIENTATIONS: dict[str, str] = {"GoPro HERO5": "YxZ"}


@dataclass(frozen=True)
class TelemetryLog:
    imu: ImuData  # SI, normalized-output axes, t from 0
    camera: str  # telemetry-parser's camera type, e.g. "GoPro"
    model: str  # e.g. "HERO5 Black"
    orientation: str | None  # from KNOWN_ORIENTATIONS, else None (unknown)
    metadata: dict[str, Any] = field(default_factory=dict)


def known_orientation(camera: str, model: str) -> str | None:
    full = f"{camera} {model}".strip()
    for prefix, s in KNOWN_ORIENTATIONS.items():
        if full.startswith(prefix):
            return s
    return None


def _rows_to_arrays(path: Path, rows: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = len(rows)
    t = np.empty(n)
    g = np.full((n, 3), np.nan)
    a = np.full((n, 3), np.nan)
    for i, r in enumerate(rows):
        try:
            t[i] = float(r["timestamp_ms"]) / 1000.0
            if r.get("gyro") is not None:
                g[i] = r["gyro"]
            if r.get("accl") is not None:
                a[i] = r["accl"]
        except (KeyError, TypeError, ValueError) as err:
            raise InputError(path, f"unexpected telemetry row {i}: {r!r} ({err})") from None
    return t, g, a


def _chunks_from_pattern(has_g: np.ndarray, has_a: np.ndarray) -> list[tuple[int, int]]:
    """Split rows into metadata chunks from the row pattern alone: a chunk starts where a sensor's run of
    samples restarts after rows without it (the index-sharing layout of ``normalized_imu``)."""
    n = len(has_g)
    starts = [0]
    for i in range(1, n):
        if (has_a[i] and not has_a[i - 1]) or (has_g[i] and not has_g[i - 1]):
            starts.append(i)
    return list(zip(starts, [*starts[1:], n], strict=True))


def _chunks_from_counts(counts: list[tuple[int, int]], n: int) -> list[tuple[int, int]] | None:
    """Chunks from the per-chunk sample counts of ``Parser.telemetry()`` (each chunk fills
    ``max(n_gyro, n_accel)`` rows); ``None`` when they do not add up to the row count."""
    out, s = [], 0
    for ng, na in counts:
        k = max(ng, na)
        if k:
            out.append((s, s + k))
            s += k
    return out if s == n else None


def split_gyro_accel(
    t: np.ndarray, g: np.ndarray, a: np.ndarray, counts: list[tuple[int, int]] | None = None
) -> tuple[ImuData, ImuData | None, bool]:
    """``(gyro samples, accelerometer samples with rebuilt times or None, rebuilt?)`` from normalized rows
    (NaN where a row has no sample). ``counts``: per-chunk ``(n_gyro, n_accel)`` when known."""
    has_g = np.isfinite(g).all(axis=1)
    has_a = np.isfinite(a).all(axis=1)
    gyro = ImuData(t[has_g], g[has_g])
    if not has_a.any():
        return gyro, None, False
    if np.array_equal(has_g, has_a):
        return gyro, ImuData(t[has_a], a[has_a]), False
    chunks = _chunks_from_counts(counts, len(t)) if counts else None
    if chunks is None:
        chunks = _chunks_from_pattern(has_g, has_a)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    ta, va = [], []
    for s, e in chunks:
        sel = has_a[s:e]
        n_a = int(sel.sum())
        if n_a == 0:
            continue
        span = (t[e] if e < len(t) else t[e - 1] + dt) - t[s]  # the chunk's time span (all its rows)
        ta.append(t[s] + np.arange(n_a) * (span / n_a))
        va.append(a[s:e][sel])
    return gyro, ImuData(np.concatenate(ta), np.concatenate(va)), True


def _chunk_counts(parser: Any) -> list[tuple[int, int]] | None:
    try:
        out = []
        for sample in parser.telemetry():
            ng = len((sample.get("Gyroscope") or {}).get("Data") or [])
            na = len((sample.get("Accelerometer") or {}).get("Data") or [])
            out.append((ng, na))
        return out
    except Exception:  # best effort: fall back to the row pattern
        return None


#: GoPro GPMF ``VFOV`` (the lens setting) codes -> the names Gyroflow's lens profiles use
GOPRO_FOV = {"W": "Wide", "M": "Medium", "N": "Narrow", "L": "Linear", "S": "SuperView", "H": "HyperView"}
_VFOV, _EISA = "0x56464f56", "0x45495341"  # GPMF fourccs as telemetry-parser names unknown keys


def camera_settings(parser: Any) -> dict[str, Any]:
    """What the file's metadata says about the recording: ``lens_setting`` (GoPro ``VFOV``: Wide, Medium,
    Linear, ...) and ``in_camera_stabilization`` (GoPro ``EISA``: ``off`` for ``N``, else the raw value, e.g.
    ``Y`` or ``HS Boost``); only the keys found."""
    out: dict[str, Any] = {}
    try:
        groups = parser.telemetry()
    except (OSError, ValueError, RuntimeError):
        return out
    for g in groups[:3] if isinstance(groups, list) else []:
        d = g.get("Default") if isinstance(g, dict) else None
        if not isinstance(d, dict):
            continue
        fov, eis = d.get(_VFOV), d.get(_EISA)
        if isinstance(fov, str) and fov.strip():
            out.setdefault("lens_setting", GOPRO_FOV.get(fov.strip(), fov.strip()))
        if isinstance(eis, str) and eis.strip():
            v = eis.strip()
            out.setdefault("in_camera_stabilization", "off" if v.upper() in ("N", "OFF", "N/A") else v)
    return out


@contextlib.contextmanager
def native_stderr_captured() -> Iterator[list[str]]:
    """Native code's writes to file descriptor 2 (a Rust panic's message and backtrace) kept off the terminal
    for the block; the list yielded holds the captured lines once the block has ended."""
    lines: list[str] = []
    try:
        saved = os.dup(2)
    except OSError:  # no descriptor 2 (an embedded interpreter): nothing to capture
        yield lines
        return
    with tempfile.TemporaryFile() as tmp:
        sys.stderr.flush()
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines += [ln for ln in tmp.read().decode(errors="replace").splitlines() if ln.strip()]


def read_telemetry(path: str | os.PathLike[str], orientation: str | None = None) -> TelemetryLog:
    """Read gyro + accelerometer with ``telemetry-parser`` (gyro timestamps; accelerometer interpolated
    onto them, ``None`` when the file has none). ``orientation`` overrides :data:`KNOWN_ORIENTATIONS`."""
    import telemetry_parser

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    if path.stat().st_size == 0:
        raise InputError(path, "file is empty")
    try:
        with native_stderr_captured() as said:
            parser = telemetry_parser.Parser(str(path))
            rows = parser.normalized_imu()
    except (OSError, ValueError, RuntimeError) as err:
        raise InputError(path, f"telemetry-parser cannot read IMU data from it ({err})") from None
    except BaseException as err:  # a panic inside the Rust reader (pyo3's PanicException is a BaseException)
        if type(err).__name__ != "PanicException":
            raise
        why = " ".join(str(err).split())[:160] or (said[0] if said else "")
        raise InputError(
            path, f"telemetry-parser failed on this file (a malformed or unsupported log: {why})"
        ) from None
    if not rows:
        raise InputError(path, "no IMU samples in the file's telemetry")
    t, g_deg, a = _rows_to_arrays(path, rows)
    has_g = np.isfinite(g_deg).all(axis=1)
    has_a = np.isfinite(a).all(axis=1)
    counts = None if np.array_equal(has_g, has_a) else _chunk_counts(parser)
    gyro, acc, resampled = split_gyro_accel(t, np.radians(g_deg), a, counts)
    if len(gyro) == 0:
        raise InputError(path, "the telemetry has accelerometer but no gyroscope samples")
    gyro.validate(path)
    accel = None
    acc_rate = None
    if acc is not None and len(acc) >= 2:
        acc.validate(path)
        acc_rate = acc.rate_hz
        accel = np.stack([np.interp(gyro.t, acc.t, acc.gyro[:, k]) for k in range(3)], axis=1)
    imu = ImuData(gyro.t, gyro.gyro, accel).validate(path)
    camera = str(parser.camera or "")
    model = str(parser.model or "")
    meta = {
        "gyro_rate_hz": imu.rate_hz,
        "accel_rate_hz": acc_rate,
        "accel_retimed": bool(resampled),
        "n_rows": len(rows),
        **camera_settings(parser),
    }
    return TelemetryLog(
        imu=imu,
        camera=camera,
        model=model,
        orientation=orientation if orientation is not None else known_orientation(camera, model),
        metadata=meta,
    )

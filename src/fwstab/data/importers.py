"""Importers: recordings in other formats -> a clip folder in the SPEC 3 layout.

One pair of pure functions per format:

- ``load_<fmt>(...) -> ImportedFlight``: parse and resolve everything (IMU in SI units and raw IMU axes, the
  IMU-to-camera orientation string, camera, readout, frame times, source); nothing is written, a video is
  optional (the DeepFVS sample has none), so tests and notebooks can use it directly;
- ``import_<fmt>(..., out, ...) -> Path``: ``load_<fmt>`` then :func:`write_flight`, which needs the video
  (a clip is a video plus its motion) and a camera, checks the IMU covers the video, and writes
  ``video.<ext>`` (hard link, else copy; the input is never modified), ``imu.csv`` (SI, raw axes),
  ``frames.csv`` (when the format has frame times), ``meta.yaml``.

Formats: ``gcsv`` (Gyroflow), ``telemetry`` (anything telemetry-parser reads, e.g. GoPro GPMF in the MP4),
``deepfvs`` (the DeepFVS dataset layout), ``fwstab_log`` (the paper's raw counts log), ``csv`` (a plain table
``t,gx,gy,gz[,ax,ay,az]`` with configurable units).

Conventions:

- ``imu.csv`` keeps the IMU's own axes; ``meta.imu_orientation`` records the mapping to camera axes (SPEC 2),
  so a later sync can fix a wrong string in ``meta.yaml`` alone. Where it came from (argument, the file, a
  known-camera table, or the ``"XYZ"`` default) is in ``meta.import.orientation_source``.
- ``lens``: a Gyroflow lens-profile JSON path, or a dict of intrinsics (:func:`camera_from_dict` keys:
  ``model``, ``fx, fy, cx, cy`` or ``K``, ``dist``, optional ``width, height``; plus optional ``readout`` in s
  or ``lens_profile: <json>``). Intrinsics for another resolution of the same aspect ratio are scaled to the
  video. Absent: the format's own camera (DeepFVS: ``f = width / fov``; FWStab log: the Walksnail Avatar Pro
  profile of SPEC 4), else an :class:`InputError` asks for one.
- readout: the ``readout`` argument (s), else the log's own (gcsv ``frame_readout_time``, DeepFVS
  ``rs_time_us``), else the lens profile's, else 0 (global shutter), recorded in
  ``meta.import.readout_source``.
- Coverage: the IMU must span ``[first frame start, last frame start + readout]`` on the IMU clock
  (``t_video = t_imu + time_offset``), up to ``coverage_tolerance`` seconds at each end (default two IMU
  sample periods: the DeepFVS gyro starts ~4.6 ms after its first frame).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from fwstab.data.clip import ClipMeta, write_clip
from fwstab.errors import InputError
from fwstab.geometry.camera import (
    WALKSNAIL_AVATAR_PRO,
    WALKSNAIL_READOUT_S,
    CameraModel,
    camera_from_dict,
)
from fwstab.imu.data import ImuData
from fwstab.io.atomic import atomic_file
from fwstab.io.frames import FrameTimes
from fwstab.io.gcsv import check_orientation
from fwstab.io.video import probe_video

LensSpec = str | os.PathLike | Mapping[str, Any] | CameraModel | None


@dataclass(frozen=True)
class ImportedFlight:
    """Everything an importer parsed, before anything is written.

    ``imu`` is SI (s, rad/s, m/s^2) in the raw IMU axes on the IMU clock; ``orientation`` maps it to camera
    axes; ``camera`` is for the video's resolution when the video is known; ``readout`` in s;
    ``frame_times`` on the video clock when the format records them (else the container's timestamps).
    """

    imu: ImuData
    orientation: str
    format: str
    imu_path: Path
    video: Path | None = None
    camera: CameraModel | None = None
    readout: float = 0.0
    frame_times: FrameTimes | None = None
    time_offset: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)  # goes to meta.yaml under "import"
    side_files: dict[str, str] = field(default_factory=dict, repr=False)  # name -> text, written beside


# ------------------------------------------------------------------------------------------ helpers
def _video_size(video: Path | None) -> tuple[int, int] | None:
    if video is None:
        return None
    info = probe_video(video)
    return info.width, info.height


def _fit_camera(cam: CameraModel, size: tuple[int, int] | None, where: Any) -> CameraModel:
    if size is None or (cam.width, cam.height) == tuple(size):
        return cam
    w, h = size
    if abs(cam.width / cam.height - w / h) > 0.01 * (w / h):
        raise InputError(
            where,
            f"the lens is for {cam.width}x{cam.height} but the video is {w}x{h} (a different aspect ratio)",
        )
    return cam.scaled(w, h)


def resolve_lens(lens: LensSpec, video_size: tuple[int, int] | None) -> tuple[CameraModel | None, float | None, str]:
    """``(camera at the video size, readout from the lens or None, description)``; ``(None, None, "")`` when
    ``lens`` is None."""
    if lens is None:
        return None, None, ""
    if isinstance(lens, CameraModel):
        return _fit_camera(lens, video_size, "lens"), None, "camera model"
    if isinstance(lens, (str, os.PathLike)):
        from fwstab.io.lens_profile import read_lens_profile

        prof = read_lens_profile(lens)
        return (
            _fit_camera(prof.camera, video_size, lens),
            prof.readout,
            f"lens profile {Path(lens).name} ({prof.name})",
        )
    if isinstance(lens, Mapping):
        d = dict(lens)
        readout = d.pop("readout", None)
        if readout is not None:
            readout = _seconds(readout, "lens.readout")
        if "lens_profile" in d:
            cam, ro, desc = resolve_lens(str(d.pop("lens_profile")), video_size)
            if d:
                raise InputError("lens", f"unknown keys beside lens_profile: {sorted(d)}")
            return cam, readout if readout is not None else ro, desc
        if video_size is not None:
            d.setdefault("width", video_size[0])
            d.setdefault("height", video_size[1])
        elif "width" not in d or "height" not in d:
            return None, readout, "intrinsics (for the video's size, once it is given)"
        try:
            cam = camera_from_dict(d)
        except (ValueError, TypeError) as err:
            raise InputError("lens", str(err)) from None
        return _fit_camera(cam, video_size, "lens"), readout, "intrinsics"
    raise InputError("lens", f"lens must be a lens-profile path or a dict of intrinsics, got {type(lens).__name__}")


def _need(v: Any, what: str, fmt: str) -> None:
    if v is None or (isinstance(v, str) and not v.strip()):
        raise InputError(None, f"the {fmt} importer needs {what}=<path>")


def _seconds(v: Any, what: str) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise InputError(None, f"{what} must be a number of seconds, got {v!r}") from None
    if not math.isfinite(x) or x < 0:
        raise InputError(None, f"{what} must be >= 0 seconds, got {v!r}")
    return x


def _finish(
    fmt: str,
    imu: ImuData,
    imu_path: Path,
    *,
    video: str | os.PathLike[str] | None,
    lens: LensSpec,
    orientation: str | None,
    format_orientation: str | None,
    orientation_from: str,
    readout: float | None,
    format_readout: float | None,
    format_camera: CameraModel | None = None,
    frame_times: FrameTimes | None = None,
    time_offset: float = 0.0,
    extra: dict[str, Any] | None = None,
) -> ImportedFlight:
    """Shared resolution of orientation, video, camera, readout (see the module docstring)."""
    vid = Path(video) if video is not None else None
    if orientation is not None:
        orient, o_src = orientation, "argument"
    elif format_orientation is not None:
        orient, o_src = format_orientation, orientation_from
    else:
        orient, o_src = "XYZ", "default (unknown: check it, e.g. with the sync step)"
    check_orientation(imu_path, orient)
    size = _video_size(vid)
    cam, lens_ro, lens_desc = resolve_lens(lens, size)
    if cam is None and format_camera is not None:
        cam, lens_desc = _fit_camera(format_camera, size, imu_path), f"{fmt} camera"
    if readout is not None:
        ro, r_src = _seconds(readout, "readout"), "argument"
    elif format_readout is not None:
        ro, r_src = float(format_readout), f"{fmt} log"
    elif lens_ro is not None and lens_ro > 0:
        ro, r_src = float(lens_ro), "lens"
    else:
        ro, r_src = 0.0, "unknown (0 = global shutter assumed)"
    info = {
        "format": fmt,
        "imu_file": str(imu_path),
        "video_file": str(vid) if vid is not None else None,
        "orientation_source": o_src,
        "readout_source": r_src,
        "camera_source": lens_desc or None,
    }
    info.update(extra or {})
    return ImportedFlight(
        imu=imu,
        orientation=orient,
        format=fmt,
        imu_path=imu_path,
        video=vid,
        camera=cam,
        readout=ro,
        frame_times=frame_times,
        time_offset=float(time_offset),
        extra=info,
    )


def video_frame_span(path: str | os.PathLike[str]) -> tuple[int, float, float]:
    """``(frame count, first pts, last pts)`` of the first video stream from its packets (no decoding)."""
    import av

    path = Path(path)
    probe_video(path)  # clear errors for a missing / unreadable file
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        tb = s.time_base
        pts = [p.pts for p in c.demux(s) if p.pts is not None and p.size > 0]
    if not pts:
        raise InputError(path, "no video frames")
    return len(pts), float(min(pts) * tb), float(max(pts) * tb)


def check_coverage(flight: ImportedFlight, tolerance: float | None = None) -> tuple[float, float]:
    """Raise :class:`InputError` (naming the IMU file) unless the IMU spans the video; returns the video span
    ``(t0, t1)`` on the video clock."""
    if flight.frame_times is not None:
        t0, t1 = float(flight.frame_times.t_start[0]), float(flight.frame_times.t_start[-1])
    elif flight.video is not None:
        _, t0, t1 = video_frame_span(flight.video)
    else:
        raise InputError(flight.imu_path, "no video and no frame times: nothing to check the IMU against")
    t1 += flight.readout
    flight.imu.check_covers(t0 - flight.time_offset, t1 - flight.time_offset, flight.imu_path, tolerance)
    return t0, t1


def _yaml_safe(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _yaml_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_yaml_safe(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    return v


def write_flight(
    flight: ImportedFlight,
    out: str | os.PathLike[str],
    overwrite: bool = False,
    category: str = "unknown",
    licence: str = "",
    coverage_tolerance: float | None = None,
) -> Path:
    """Write ``flight`` as a clip folder (atomically); needs its video and camera. Returns the folder."""
    out = Path(out)
    if flight.video is None:
        raise InputError(flight.imu_path, "a clip needs its video: pass video=<file>")
    if flight.camera is None:
        raise InputError(
            flight.video,
            "a lens is needed: pass lens=<Gyroflow lens profile .json> or lens={model, fx, fy, cx, cy, dist}",
        )
    n, _, _ = video_frame_span(flight.video)
    if flight.frame_times is not None and len(flight.frame_times) != n:
        raise InputError(
            flight.video,
            f"the video has {n} frames but the {flight.format} log times {len(flight.frame_times)}",
        )
    check_coverage(flight, coverage_tolerance)
    info = probe_video(flight.video)
    ext = flight.video.suffix.lower() or ".mp4"
    meta = ClipMeta(
        camera=flight.camera,
        readout=float(flight.readout),
        imu_orientation=flight.orientation,
        time_offset=float(flight.time_offset),
        fps=float(info.fps) if info.fps else None,
        category=str(category),
        source=f"{flight.format}: {flight.imu_path}",
        licence=str(licence),
        video=f"video{ext}",
        extra={"import": _yaml_safe(flight.extra)},
    )
    write_clip(out, meta, flight.imu, video=flight.video, frame_times=flight.frame_times, overwrite=overwrite)
    for name, text in flight.side_files.items():
        with atomic_file(out / name) as tmp:
            tmp.write_text(text)
    return out


# -------------------------------------------------------------------------------------------- gcsv
def load_gcsv(
    imu: str | os.PathLike[str],
    video: str | os.PathLike[str] | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
) -> ImportedFlight:
    """A Gyroflow ``.gcsv`` (orientation, readout and scales from its header)."""
    from fwstab.io.gcsv import read_gcsv

    _need(imu, "imu", "gcsv")
    path = Path(imu)
    log = read_gcsv(path, orientation=orientation)
    return _finish(
        "gcsv",
        log.imu,
        path,
        video=video,
        lens=lens,
        orientation=orientation,
        format_orientation=log.orientation,
        orientation_from="gcsv header",
        readout=readout,
        format_readout=log.readout,
        time_offset=time_offset,
        extra={"gcsv_header": dict(log.metadata)},
    )


def import_gcsv(
    imu: str | os.PathLike[str],
    out: str | os.PathLike[str],
    video: str | os.PathLike[str] | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
    overwrite: bool = False,
    category: str = "unknown",
    licence: str = "",
    coverage_tolerance: float | None = None,
) -> Path:
    f = load_gcsv(imu, video, lens, orientation, readout, time_offset)
    return write_flight(f, out, overwrite, category, licence, coverage_tolerance)


# --------------------------------------------------------------------------------------- telemetry
def load_telemetry(
    video: str | os.PathLike[str] | None = None,
    imu: str | os.PathLike[str] | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
) -> ImportedFlight:
    """IMU via ``telemetry-parser`` from ``imu`` (default: the video file itself, e.g. a GoPro MP4)."""
    from fwstab.io.telemetry import read_telemetry

    src = imu if imu is not None else video
    if src is None:
        raise InputError(None, "telemetry import needs video=<file> (or imu=<log telemetry-parser reads>)")
    path = Path(src)
    log = read_telemetry(path)
    return _finish(
        "telemetry",
        log.imu,
        path,
        video=video,
        lens=lens,
        orientation=orientation,
        format_orientation=log.orientation,
        orientation_from=f"known camera ({log.camera} {log.model})",
        readout=readout,
        format_readout=None,
        time_offset=time_offset,
        extra={"camera": log.camera, "model": log.model, **_yaml_safe(log.metadata)},
    )


def import_telemetry(
    video: str | os.PathLike[str],
    out: str | os.PathLike[str],
    imu: str | os.PathLike[str] | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
    overwrite: bool = False,
    category: str = "unknown",
    licence: str = "",
    coverage_tolerance: float | None = None,
) -> Path:
    f = load_telemetry(video, imu, lens, orientation, readout, time_offset)
    return write_flight(f, out, overwrite, category, licence, coverage_tolerance)


# ----------------------------------------------------------------------------------------- deepfvs
def load_deepfvs(
    imu: str | os.PathLike[str],
    video: str | os.PathLike[str] | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
    width: int | None = None,
    height: int | None = None,
    exposure_shift: float = -0.5,
    find_video: bool = True,
) -> ImportedFlight:
    """A DeepFVS clip folder (``imu`` = the folder). ``video`` defaults to the folder's only ``*.mp4`` when
    ``find_video``; the camera is the dataset's pinhole (``f = width / fov``) at the video's size, else at
    ``width x height`` (default 1920x1080, the DeepFVS loader's)."""
    from fwstab.io.deepfvs import read_deepfvs

    _need(imu, "imu", "deepfvs")
    folder = Path(imu)
    if video is None and find_video and folder.is_dir():
        mp4s = sorted(folder.glob("*.mp4"))
        if len(mp4s) == 1:
            video = mp4s[0]
    size = _video_size(Path(video)) if video is not None else None
    w, h = size if size is not None else (width or 1920, height or 1080)
    log = read_deepfvs(folder, width=w, height=h, exposure_shift=exposure_shift)
    ois = log.ois
    side = {}
    if ois is not None:
        rows = "\n".join(
            f"{t:.9f},{sx:.6f},{sy:.6f},{int(fid)}"
            for t, (sx, sy), fid in zip(ois.t, ois.shift, ois.frame_id, strict=True)
        )
        side["ois.csv"] = "t,shift_x,shift_y,frame_id\n" + rows + "\n"
    extra = {
        "fov": log.fov,
        "clock_origin_ns": log.metadata["clock_origin_ns"],
        "exposure_shift": exposure_shift,
        "deepfvs_calib": log.metadata["calib"],
        "ois_file": "ois.csv (t s, shift px of the 4032-wide active array; see fwstab.io.deepfvs)" if ois else None,
    }
    f = _finish(
        "deepfvs",
        log.imu,
        folder,
        video=video,
        lens=lens,
        orientation=orientation,
        format_orientation=log.orientation,
        orientation_from="DeepFVS loader convention",
        readout=readout,
        format_readout=log.readout,
        format_camera=log.camera,
        frame_times=log.frames,
        time_offset=time_offset,
        extra=extra,
    )
    return replace(f, side_files=side)


def import_deepfvs(
    imu: str | os.PathLike[str],
    out: str | os.PathLike[str],
    video: str | os.PathLike[str] | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
    overwrite: bool = False,
    category: str = "unknown",
    licence: str = "",
    coverage_tolerance: float | None = None,
    width: int | None = None,
    height: int | None = None,
    exposure_shift: float = -0.5,
) -> Path:
    f = load_deepfvs(imu, video, lens, orientation, readout, time_offset, width, height, exposure_shift)
    return write_flight(f, out, overwrite, category, licence, coverage_tolerance)


# -------------------------------------------------------------------------------------- fwstab_log
def load_fwstab_log(
    imu: str | os.PathLike[str],
    video: str | os.PathLike[str] | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
    columns: Sequence[str] | None = None,
    tscale: float | None = None,
    gscale: float | None = None,
    ascale: float | None = None,
) -> ImportedFlight:
    """The paper's raw counts log (:mod:`fwstab.io.fwstab_log`); camera default: the Walksnail Avatar Pro
    profile of SPEC 4 (readout 10.01 ms), orientation default: the paper's ``"yXZ"``."""
    from fwstab.io import fwstab_log as fl

    _need(imu, "imu", "fwstab_log")
    path = Path(imu)
    log = fl.read_fwstab_log(
        path,
        columns=tuple(columns) if columns is not None else fl.DEFAULT_COLUMNS,
        tscale=fl.TIME_SCALE if tscale is None else float(tscale),
        gscale=fl.GYRO_SCALE if gscale is None else float(gscale),
        ascale=fl.ACCEL_SCALE if ascale is None else float(ascale),
        orientation=orientation if orientation is not None else fl.PAPER_ORIENTATION,
    )
    fmt_ro = log.readout
    if fmt_ro is None and lens is None:
        fmt_ro = WALKSNAIL_READOUT_S
    from_file = log.metadata.get("format") == "gcsv"
    return _finish(
        "fwstab_log",
        log.imu,
        path,
        video=video,
        lens=lens,
        orientation=orientation,
        format_orientation=log.orientation,
        orientation_from="gcsv header" if from_file else "paper rig (yXZ)",
        readout=readout,
        format_readout=fmt_ro,
        format_camera=WALKSNAIL_AVATAR_PRO,
        time_offset=time_offset,
        extra={"log_layout": _yaml_safe({k: v for k, v in log.metadata.items() if k != "columns"})},
    )


def import_fwstab_log(
    imu: str | os.PathLike[str],
    out: str | os.PathLike[str],
    video: str | os.PathLike[str] | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
    overwrite: bool = False,
    category: str = "unknown",
    licence: str = "",
    coverage_tolerance: float | None = None,
    columns: Sequence[str] | None = None,
    tscale: float | None = None,
    gscale: float | None = None,
    ascale: float | None = None,
) -> Path:
    f = load_fwstab_log(imu, video, lens, orientation, readout, time_offset, columns, tscale, gscale, ascale)
    return write_flight(f, out, overwrite, category, licence, coverage_tolerance)


# --------------------------------------------------------------------------------------- plain csv
GYRO_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
ACCEL_UNITS = {"m/s^2": 1.0 / 9.80665, "m/s2": 1.0 / 9.80665, "g": 1.0}  # -> g (fwstab_log's ascale unit)
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def read_plain_csv(
    path: str | os.PathLike[str],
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


def read_frame_times_csv(path: str | os.PathLike[str], time_unit: str = "s") -> FrameTimes:
    """Frame start times from a table ``frame,t_start`` (header row optional; other columns ignored), in
    ``time_unit``, on the IMU log's clock."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "frame-times file not found")
    if time_unit not in TIME_UNITS:
        raise InputError(path, f"time_unit must be one of {', '.join(TIME_UNITS)}, got {time_unit!r}")
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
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
    imu: str | os.PathLike[str],
    video: str | os.PathLike[str] | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
    gyro_unit: str = "rad/s",
    accel_unit: str = "m/s^2",
    time_unit: str = "s",
    columns: Sequence[str] | None = None,
    frames: str | os.PathLike[str] | None = None,
) -> ImportedFlight:
    _need(imu, "imu", "csv")
    path = Path(imu)
    data = read_plain_csv(path, gyro_unit, accel_unit, time_unit, columns)
    frame_times = None
    if frames is not None:
        frame_times = read_frame_times_csv(frames, time_unit)
        if video is not None:
            n = probe_video(video).n_frames
            if n and n != len(frame_times):
                raise InputError(frames, f"{len(frame_times)} frame times but the video has {n} frames")
    return _finish(
        "csv",
        data,
        path,
        video=video,
        lens=lens,
        orientation=orientation,
        format_orientation=None,
        orientation_from="",
        readout=readout,
        format_readout=None,
        time_offset=time_offset,
        frame_times=frame_times,
        extra={"units": {"gyro": gyro_unit, "accel": accel_unit, "time": time_unit}},
    )


def import_csv(
    imu: str | os.PathLike[str],
    out: str | os.PathLike[str],
    video: str | os.PathLike[str] | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
    overwrite: bool = False,
    category: str = "unknown",
    licence: str = "",
    coverage_tolerance: float | None = None,
    gyro_unit: str = "rad/s",
    accel_unit: str = "m/s^2",
    time_unit: str = "s",
    columns: Sequence[str] | None = None,
    frames: str | os.PathLike[str] | None = None,
) -> Path:
    f = load_csv(imu, video, lens, orientation, readout, time_offset, gyro_unit, accel_unit, time_unit, columns, frames)
    return write_flight(f, out, overwrite, category, licence, coverage_tolerance)


IMPORTERS = {
    "gcsv": import_gcsv,
    "telemetry": import_telemetry,
    "deepfvs": import_deepfvs,
    "fwstab_log": import_fwstab_log,
    "csv": import_csv,
}

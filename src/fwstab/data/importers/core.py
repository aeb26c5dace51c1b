"""The importer core: a :class:`Recording` (what a format's loader parsed) -> a clip folder (SPEC 3).

A loader (``load_<fmt>`` in :mod:`~fwstab.data.importers.loaders` / :mod:`~fwstab.data.importers.plain_csv`)
only parses and resolves: it writes nothing, and a video is optional (the DeepFVS sample has none), so tests,
notebooks and ``fwstab.stabilize`` use loaders directly. :func:`import_recording` runs one loader and
:func:`write_recording`, which needs the video (a clip is a video plus its motion) and a camera, checks the
IMU covers the video, and writes ``video.<ext>`` (hard link, else copy; the input is never modified),
``imu.csv`` (SI, raw axes), ``frames.csv`` (when the format has frame times), ``meta.yaml`` and the format's
side files.

Conventions (:func:`resolve_recording`, shared by every loader):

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
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fwstab.data.clip import ClipMeta, write_clip
from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel, camera_from_dict
from fwstab.imu.data import ImuData
from fwstab.io.atomic import atomic_file
from fwstab.io.frames import FrameTimes
from fwstab.io.gcsv import check_orientation
from fwstab.io.video import probe_video

PathLike = str | os.PathLike[str]
LensSpec = str | os.PathLike | Mapping[str, Any] | CameraModel | None


@dataclass(frozen=True)
class Recording:
    """Everything a loader parsed, before anything is written.

    ``imu`` is SI (s, rad/s, m/s^2) in the raw IMU axes on the IMU clock; ``orientation`` maps it to camera
    axes; ``camera`` is for the video's resolution when the video is known; ``readout`` in s;
    ``frame_times`` on the video clock when the format records them (else the container's timestamps);
    ``extra`` goes to ``meta.yaml`` under ``import``; ``side_files`` (name -> text) are written beside.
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
    extra: dict[str, Any] = field(default_factory=dict)
    side_files: dict[str, str] = field(default_factory=dict, repr=False)


#: a ``load_<fmt>``: called with the common source options by keyword (``imu, video, lens, orientation,
#: readout, time_offset``) plus its own, returns the :class:`Recording`
Loader = Callable[..., Recording]


# ------------------------------------------------------------------------------------------ helpers
def frame_size(video: Path | None) -> tuple[int, int] | None:
    """``(width, height)`` of ``video``, None without one."""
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


def need_path(v: Any, what: str, fmt: str) -> None:
    """Refuse a missing required path option ``what`` of the ``fmt`` loader."""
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


def yaml_safe(v: Any) -> Any:
    """``v`` with numpy scalars, tuples and paths turned into plain YAML types (for ``meta.yaml``)."""
    if isinstance(v, Mapping):
        return {str(k): yaml_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [yaml_safe(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    return v


def resolve_recording(
    fmt: str,
    imu: ImuData,
    imu_path: Path,
    *,
    video: PathLike | None,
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
) -> Recording:
    """The :class:`Recording` of a parsed log: orientation, video, camera and readout resolved by the rules
    of the module docstring (the argument, else the format's own value, else the fallback), each with its
    source in ``extra``."""
    vid = Path(video) if video is not None else None
    if orientation is not None:
        orient, o_src = orientation, "argument"
    elif format_orientation is not None:
        orient, o_src = format_orientation, orientation_from
    else:
        orient, o_src = "XYZ", "default (unknown: check it, e.g. with the sync step)"
    check_orientation(imu_path, orient)
    size = frame_size(vid)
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
    return Recording(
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


def video_frame_span(path: PathLike) -> tuple[int, float, float]:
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


def check_coverage(rec: Recording, tolerance: float | None = None) -> tuple[float, float]:
    """Raise :class:`InputError` (naming the IMU file) unless the IMU spans the video; returns the video span
    ``(t0, t1)`` on the video clock."""
    if rec.frame_times is not None:
        t0, t1 = float(rec.frame_times.t_start[0]), float(rec.frame_times.t_start[-1])
    elif rec.video is not None:
        _, t0, t1 = video_frame_span(rec.video)
    else:
        raise InputError(rec.imu_path, "no video and no frame times: nothing to check the IMU against")
    t1 += rec.readout
    rec.imu.check_covers(t0 - rec.time_offset, t1 - rec.time_offset, rec.imu_path, tolerance)
    return t0, t1


# ------------------------------------------------------------------------------------------ writing
def write_recording(
    rec: Recording,
    out: PathLike,
    *,
    overwrite: bool = False,
    category: str = "unknown",
    licence: str = "",
    coverage_tolerance: float | None = None,
) -> Path:
    """Write ``rec`` as a clip folder (atomically); needs its video and camera. Returns the folder."""
    out = Path(out)
    if rec.video is None:
        raise InputError(rec.imu_path, "a clip needs its video: pass video=<file>")
    if rec.camera is None:
        raise InputError(
            rec.video,
            "a lens is needed: pass lens=<Gyroflow lens profile .json> or lens={model, fx, fy, cx, cy, dist}",
        )
    n, _, _ = video_frame_span(rec.video)
    if rec.frame_times is not None and len(rec.frame_times) != n:
        raise InputError(
            rec.video,
            f"the video has {n} frames but the {rec.format} log times {len(rec.frame_times)}",
        )
    check_coverage(rec, coverage_tolerance)
    info = probe_video(rec.video)
    ext = rec.video.suffix.lower() or ".mp4"
    meta = ClipMeta(
        camera=rec.camera,
        readout=float(rec.readout),
        imu_orientation=rec.orientation,
        time_offset=float(rec.time_offset),
        fps=float(info.fps) if info.fps else None,
        category=str(category),
        source=f"{rec.format}: {rec.imu_path}",
        licence=str(licence),
        video=f"video{ext}",
        extra={"import": yaml_safe(rec.extra)},
    )
    write_clip(out, meta, rec.imu, video=rec.video, frame_times=rec.frame_times, overwrite=overwrite)
    for name, text in rec.side_files.items():
        with atomic_file(out / name) as tmp:
            tmp.write_text(text)
    return out


def import_recording(
    load: Loader,
    out: PathLike,
    *,
    imu: PathLike | None = None,
    video: PathLike | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
    overwrite: bool = False,
    category: str = "unknown",
    licence: str = "",
    coverage_tolerance: float | None = None,
    **format_options: Any,
) -> Path:
    """Import one recording as the clip folder ``out``: ``load`` (a ``load_<fmt>``) reads ``imu`` / ``video``
    with ``lens``, ``orientation``, ``readout``, ``time_offset`` and the format's own ``format_options``
    (e.g. ``gyro_unit="deg/s"`` for ``load_csv``), then :func:`write_recording` writes it (``overwrite``,
    ``category``, ``licence``, ``coverage_tolerance``). Returns the folder.

    ``import_recording(load_gcsv, "clips/c1", imu="f.gcsv", video="f.mp4", lens="lens.json")``
    """
    rec = load(
        imu=imu,
        video=video,
        lens=lens,
        orientation=orientation,
        readout=readout,
        time_offset=time_offset,
        **format_options,
    )
    return write_recording(
        rec, out, overwrite=overwrite, category=category, licence=licence, coverage_tolerance=coverage_tolerance
    )

"""The importer core: a loader's :class:`FormatLog` (what the file says) + the user's
:class:`RecordingOptions` -> a :class:`Recording` -> a clip folder (SPEC 3).

Loaders (``load_<fmt>`` in :mod:`~fwstab.data.importers.loaders` / :mod:`~fwstab.data.importers.plain_csv`)
only parse; :func:`resolve_recording` applies the options by the rules below (one copy for every format),
:func:`load_recording` does both, and :func:`import_recording` then :func:`write_recording`: it needs the video
and a camera, checks the IMU covers the video, and writes ``video.<ext>`` (hard link, else copy; the input is
never modified), ``imu.csv`` (SI, raw axes), ``frames.csv`` (when the format has frame times), ``meta.yaml``
and the format's side files. A video is optional until writing (the DeepFVS sample has none).

Rules, each value's source recorded in ``meta.import``:

- orientation: the option, else the format's (the file, a known-camera table), else ``"XYZ"``. ``imu.csv``
  keeps the IMU's own axes and ``meta.imu_orientation`` maps them to camera axes (SPEC 2), so a later sync
  can fix a wrong string in ``meta.yaml`` alone.
- camera: ``lens`` (a Gyroflow lens-profile JSON path, or a dict for :func:`camera_from_dict` plus optional
  ``readout`` in s or ``lens_profile: <json>``), scaled to the video when the aspect ratio agrees; else the
  format's own camera (DeepFVS ``f = width / fov``, FWStab log: the SPEC 4 Walksnail profile).
- readout: the option, else the log's own (gcsv ``frame_readout_time``, DeepFVS ``rs_time_us``; without a
  ``lens``, the format camera's), else the lens profile's, else 0 (global shutter).
- coverage: the IMU must span ``[first frame start, last frame start + readout]`` on the IMU clock
  (``t_video = t_imu + time_offset``), up to ``coverage_tolerance`` s at each end (default two IMU sample
  periods: the DeepFVS gyro starts ~4.6 ms after its first frame).
"""

from __future__ import annotations

import inspect
import logging
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from fwstab.data.clip import ClipMeta, write_clip
from fwstab.data.importers.lens import CameraHint, LensSpec, _fit_camera, _seconds, lens_note, resolve_lens
from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel, readout_problem
from fwstab.imu.data import ImuData
from fwstab.io.atomic import atomic_file
from fwstab.io.frames import FrameTimes
from fwstab.io.gcsv import check_orientation
from fwstab.io.video import probe_video

log = logging.getLogger(__name__)

PathLike = str | os.PathLike[str]


@dataclass(frozen=True)
class FormatLog:
    """What a format's file says (a loader's result), before the user's options.

    ``imu``: SI (s, rad/s, m/s^2), raw IMU axes, IMU clock, read from ``path``; ``orientation``: the format's
    IMU-to-camera string (None: unknown) and ``orientation_from`` where it came from; ``readout``: the log's
    own (s); ``camera``: the format's own, with ``camera_readout`` (s) used when no ``lens`` is given;
    ``frame_times`` (video clock), read from ``frames_file`` when the user named one (then its count must
    match the video's); ``video``: the one the loader used (DeepFVS: its folder's ``*.mp4``); ``extra`` and
    ``side_files`` as in :class:`Recording`.
    """

    format: str
    imu: ImuData
    path: Path
    orientation: str | None = None
    orientation_from: str = ""
    readout: float | None = None
    camera: CameraModel | None = None
    camera_readout: float | None = None
    frame_times: FrameTimes | None = None
    frames_file: Path | None = None
    video: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    side_files: dict[str, str] = field(default_factory=dict, repr=False)


@dataclass(frozen=True)
class RecordingOptions:
    """The user's options common to every format (``conf/import.yaml``): ``video`` (needed to write),
    ``lens`` (:data:`LensSpec`), ``orientation`` and ``readout`` (None: the format's, see the module
    docstring), ``time_offset`` (s, ``t_video = t_imu + time_offset``). Checked where they are used
    (:func:`resolve_recording`)."""

    video: PathLike | None = None
    lens: LensSpec = None
    orientation: str | None = None
    readout: float | None = None
    time_offset: float = 0.0


@dataclass(frozen=True)
class Recording:
    """A :class:`FormatLog` resolved with the :class:`RecordingOptions`, before anything is written.

    ``imu`` as in the log; ``orientation`` maps it to camera axes; ``camera`` is for the video's resolution
    when the video is known; ``readout`` in s; ``frame_times`` on the video clock when the format records
    them (else the container's timestamps); ``extra`` goes to ``meta.yaml`` under ``import``;
    ``side_files`` (name -> text) are written beside.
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


#: a ``load_<fmt>``: ``load(imu, **format options) -> FormatLog``; a keyword-only parameter named like a
#: :class:`RecordingOptions` field (``orientation``, ``video``) receives that option, for a reader that needs
#: it to parse (:func:`load_recording`)
Loader = Callable[..., FormatLog]


# ------------------------------------------------------------------------------------------ helpers
def frame_size(video: Path | None) -> tuple[int, int] | None:
    """``(width, height)`` of ``video``, None without one."""
    if video is None:
        return None
    info = probe_video(video)
    return info.width, info.height


def need_path(v: Any, what: str, fmt: str) -> None:
    """Refuse a missing required path option ``what`` of the ``fmt`` loader."""
    if v is None or (isinstance(v, str) and not v.strip()):
        raise InputError(None, f"the {fmt} importer needs {what}=<path>")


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


def camera_hint(log: FormatLog, video: Path | None) -> CameraHint:
    """The camera a log's metadata names (telemetry-parser: ``camera`` = brand, ``model``; the lens setting
    and in-camera stabilization it records) and the video's frame rate, for ``lens=auto``."""
    fps = None
    if video is not None and Path(video).is_file():
        fps = float(probe_video(video).fps) or None
    setting = log.extra.get("lens_setting")
    eis = log.extra.get("in_camera_stabilization")
    return CameraHint(
        str(log.extra.get("camera") or ""),
        str(log.extra.get("model") or ""),
        fps,
        str(setting) if setting else None,
        str(eis) if eis is not None else None,
        str(log.path),
    )


def resolve_recording(log: FormatLog, options: RecordingOptions) -> Recording:
    """The :class:`Recording` of a parsed log: orientation, video, camera and readout resolved by the rules
    of the module docstring (the option, else the format's own value, else the fallback), each with its
    source in ``extra``."""
    fmt, path = log.format, log.path
    vid = Path(options.video) if options.video is not None else log.video
    if log.frames_file is not None and log.frame_times is not None and vid is not None:
        n = probe_video(vid).n_frames
        if n and n != len(log.frame_times):
            raise InputError(log.frames_file, f"{len(log.frame_times)} frame times but the video has {n} frames")
    if options.orientation is not None:
        orient, o_src = options.orientation, "argument"
    elif log.orientation is not None:
        orient, o_src = log.orientation, log.orientation_from
    else:
        orient, o_src = "XYZ", "default (unknown: check it, e.g. with the sync step)"
    check_orientation(path, orient)
    size = frame_size(vid)
    hint = camera_hint(log, vid)
    lens = options.lens
    if lens is None and log.camera is None and (hint.brand or hint.model) and size is not None:
        lens = "auto"  # the file's metadata names the camera: the lens database's profile for it
    cam, lens_ro, lens_desc = resolve_lens(lens, size, hint)
    if cam is None and log.camera is not None:
        cam, lens_desc = _fit_camera(log.camera, size, path), f"{fmt} camera"
    format_ro = log.readout
    if format_ro is None and options.lens is None:
        format_ro = log.camera_readout
    if options.readout is not None:
        ro, r_src = _seconds(options.readout, "readout"), "argument"
    elif format_ro is not None:
        ro, r_src = float(format_ro), f"{fmt} log"
    elif lens_ro is not None and lens_ro > 0:
        ro, r_src = float(lens_ro), "lens"
    else:
        ro, r_src = 0.0, "unknown (0 = global shutter assumed)"
    problem = readout_problem(ro, hint.fps)
    if problem is not None:
        lens_name = lens if isinstance(lens, (str, os.PathLike)) else "lens"
        where = {"argument": "readout", "lens": lens_name}.get(r_src, path)
        raise InputError(where, f"readout {ro:g} s ({r_src}) {problem}")
    info = {
        "format": fmt,
        "imu_file": str(path),
        "video_file": str(vid) if vid is not None else None,
        "orientation_source": o_src,
        "readout_source": r_src,
        "camera_source": lens_desc or None,
    }
    info.update(log.extra)
    return Recording(
        imu=log.imu,
        orientation=orient,
        format=fmt,
        imu_path=path,
        video=vid,
        camera=cam,
        readout=ro,
        frame_times=log.frame_times,
        time_offset=float(options.time_offset),
        extra=info,
        side_files=dict(log.side_files),
    )


def load_recording(
    load: Loader, imu: PathLike | None = None, options: RecordingOptions | None = None, **format_options: Any
) -> Recording:
    """``load`` (a ``load_<fmt>``) on ``imu`` with its ``format_options``, resolved with ``options``
    (:func:`resolve_recording`); writes nothing. The loader also gets the options it names as parameters
    (see :data:`Loader`).

    ``load_recording(load_gcsv, "f.gcsv", RecordingOptions(video="f.mp4", lens="lens.json"))``
    """
    options = RecordingOptions() if options is None else options
    params = inspect.signature(load).parameters
    wanted = {f.name: getattr(options, f.name) for f in fields(options) if f.name in params}
    return resolve_recording(load(imu, **wanted, **format_options), options)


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


#: the offsets the sync searches (s; ``motion.prepare.sync.search_s``): an import keeps a log that could cover
#: the video under one of them
SYNC_SEARCH_S = 0.5


def _coverable(rec: Recording, search: float) -> bool:
    """Whether some offset within ``±search`` s (and the stabilizer's few-frame bridging) lets the log span
    the video."""
    if rec.frame_times is not None:
        t0, t1 = float(rec.frame_times.t_start[0]), float(rec.frame_times.t_start[-1])
    elif rec.video is not None:
        _, t0, t1 = video_frame_span(rec.video)
    else:
        return False
    t1 += rec.readout
    slack = 4.0 / max(float(probe_video(rec.video).fps), 1.0) if rec.video is not None else 0.0
    lo, hi = t1 - float(rec.imu.t[-1]), t0 - float(rec.imu.t[0])  # offsets under which it covers
    o = rec.time_offset
    return lo - slack <= hi + slack and lo - slack <= o + search and hi + slack >= o - search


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
def _searched_orientation(rec: Recording, find: Callable[..., tuple[str, str]]) -> Recording:
    from dataclasses import replace

    from fwstab.io.video import container_frame_times

    t_start = rec.frame_times.t_start if rec.frame_times is not None else container_frame_times(rec.video)[0]
    orient, note = find(rec.video, rec.imu, rec.camera, rec.readout, t_start)
    log.info(f"{rec.imu_path}: {note}")
    return replace(rec, orientation=orient, extra={**rec.extra, "orientation_source": note})


def write_recording(
    rec: Recording,
    out: PathLike,
    *,
    overwrite: bool = False,
    category: str = "unknown",
    licence: str = "",
    coverage_tolerance: float | None = None,
    find_orientation: Callable[..., tuple[str, str]] | None = None,
) -> Path:
    """Write ``rec`` as a clip folder (atomically); needs its video and camera. Returns the folder.
    ``find_orientation(video, imu_raw, camera, readout, frame_start_times) -> (orientation, note)`` chooses an
    orientation nobody gave (the import app passes :class:`fwstab.motion.orientation.OrientationSearch`)."""
    out = Path(out)
    if rec.video is None:
        raise InputError(rec.imu_path, "a clip needs its video: pass video=<file>")
    if rec.camera is None:
        raise InputError(
            rec.video,
            "a lens is needed: pass lens=<Gyroflow lens profile .json>, lens=auto (the lens database, fwstab "
            "lens search=...) or lens={model, fx, fy, cx, cy, dist}",
        )
    note = lens_note(str(rec.extra.get("camera_source") or ""))
    if note is not None:
        log.warning(f"{rec.video}: {note}")
    if str(rec.extra.get("orientation_source", "")).startswith("default") and find_orientation is not None:
        rec = _searched_orientation(rec, find_orientation)
    if str(rec.extra.get("orientation_source", "")).startswith("default"):
        log.warning(
            f"{rec.imu_path}: the IMU orientation is unknown ({rec.orientation} recorded): fwstab.stabilize "
            f"chooses it by the sync search; fwstab sync clip={out} orientations=true write_meta=true "
            "stores it"
        )
    n, _, _ = video_frame_span(rec.video)
    if rec.frame_times is not None and len(rec.frame_times) != n:
        raise InputError(
            rec.video,
            f"the video has {n} frames but the {rec.format} log times {len(rec.frame_times)}",
        )
    try:
        check_coverage(rec, coverage_tolerance)
    except InputError as err:
        # the offset is not known yet (sync comes after import): keep a log that covers the video under an
        # offset the sync searches (SYNC_SEARCH_S) and say so; stabilize / prepare judge coverage after sync
        if coverage_tolerance is not None or not _coverable(rec, SYNC_SEARCH_S):
            raise InputError(
                rec.imu_path,
                f"{err.problem}; no offset within +-{SYNC_SEARCH_S:g} s makes it cover the video (pass "
                "coverage_tolerance=<s> to import it anyway)",
            ) from None
        log.warning(
            f"{rec.imu_path}: {err.problem} at time_offset {rec.time_offset:g} s: imported; coverage is "
            "checked again once the sync has found the offset"
        )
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
    options: RecordingOptions | None = None,
    *,
    imu: PathLike | None = None,
    overwrite: bool = False,
    category: str = "unknown",
    licence: str = "",
    coverage_tolerance: float | None = None,
    find_orientation: Callable[..., tuple[str, str]] | None = None,
    **format_options: Any,
) -> Path:
    """Import one recording as the clip folder ``out``: :func:`load_recording` (``load`` reads ``imu`` with
    the format's own ``format_options``, e.g. ``gyro_unit="deg/s"`` for ``load_csv``; ``options`` apply),
    then :func:`write_recording` (``overwrite``, ``category``, ``licence``, ``coverage_tolerance``). Returns
    the folder.

    ``import_recording(load_gcsv, "clips/c1", RecordingOptions(video="f.mp4", lens="lens.json"), imu="f.gcsv")``
    """
    rec = load_recording(load, imu, options, **format_options)
    return write_recording(
        rec,
        out,
        overwrite=overwrite,
        category=category,
        licence=licence,
        coverage_tolerance=coverage_tolerance,
        find_orientation=find_orientation,
    )

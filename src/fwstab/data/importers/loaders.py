"""Loaders of the logs with a known layout: ``gcsv`` (Gyroflow), ``telemetry`` (anything telemetry-parser
reads, e.g. GoPro GPMF in the MP4), ``deepfvs`` (the DeepFVS dataset layout), ``fwstab_log`` (the paper's
raw counts log).

Each ``load_<fmt>`` parses with the matching :mod:`fwstab.io` reader and hands the result to
:func:`~fwstab.data.importers.core.resolve_recording`; nothing is written (:func:`import_recording` writes).
The first six parameters are the common source options of every loader (``imu, video, lens, orientation,
readout, time_offset``; ``telemetry`` takes ``video`` first); the others are the format's own, which its
``conf/import_format/<fmt>.yaml`` binds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from fwstab.data.importers.core import (
    LensSpec,
    PathLike,
    Recording,
    frame_size,
    need_path,
    resolve_recording,
    yaml_safe,
)
from fwstab.errors import InputError
from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO, WALKSNAIL_READOUT_S


def load_gcsv(
    imu: PathLike,
    video: PathLike | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
) -> Recording:
    """A Gyroflow ``.gcsv`` (orientation, readout and scales from its header)."""
    from fwstab.io.gcsv import read_gcsv

    need_path(imu, "imu", "gcsv")
    path = Path(imu)
    log = read_gcsv(path, orientation=orientation)
    return resolve_recording(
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


def load_telemetry(
    video: PathLike | None = None,
    imu: PathLike | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
) -> Recording:
    """IMU via ``telemetry-parser`` from ``imu`` (default: the video file itself, e.g. a GoPro MP4)."""
    from fwstab.io.telemetry import read_telemetry

    src = imu if imu is not None else video
    if src is None:
        raise InputError(None, "telemetry import needs video=<file> (or imu=<log telemetry-parser reads>)")
    path = Path(src)
    log = read_telemetry(path)
    return resolve_recording(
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
        extra={"camera": log.camera, "model": log.model, **yaml_safe(log.metadata)},
    )


def load_deepfvs(
    imu: PathLike,
    video: PathLike | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
    width: int | None = None,
    height: int | None = None,
    exposure_shift: float = -0.5,
    find_video: bool = True,
) -> Recording:
    """A DeepFVS clip folder (``imu`` = the folder). ``video`` defaults to the folder's only ``*.mp4`` when
    ``find_video``; the camera is the dataset's pinhole (``f = width / fov``) at the video's size, else at
    ``width x height`` (default 1920x1080, the DeepFVS loader's). The OIS log becomes the side file
    ``ois.csv``."""
    from fwstab.io.deepfvs import read_deepfvs

    need_path(imu, "imu", "deepfvs")
    folder = Path(imu)
    if video is None and find_video and folder.is_dir():
        mp4s = sorted(folder.glob("*.mp4"))
        if len(mp4s) == 1:
            video = mp4s[0]
    size = frame_size(Path(video)) if video is not None else None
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
    rec = resolve_recording(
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
    return replace(rec, side_files=side)


def load_fwstab_log(
    imu: PathLike,
    video: PathLike | None = None,
    lens: LensSpec = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float = 0.0,
    columns: Sequence[str] | None = None,
    tscale: float | None = None,
    gscale: float | None = None,
    ascale: float | None = None,
) -> Recording:
    """The paper's raw counts log (:mod:`fwstab.io.fwstab_log`); camera default: the Walksnail Avatar Pro
    profile of SPEC 4 (readout 10.01 ms), orientation default: the paper's ``"yXZ"``."""
    from fwstab.io import fwstab_log as fl

    need_path(imu, "imu", "fwstab_log")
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
    return resolve_recording(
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
        extra={"log_layout": yaml_safe({k: v for k, v in log.metadata.items() if k != "columns"})},
    )

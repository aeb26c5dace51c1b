"""Loaders of the logs with a known layout: ``gcsv`` (Gyroflow), ``telemetry`` (anything telemetry-parser
reads, e.g. GoPro GPMF in the MP4), ``deepfvs`` (the DeepFVS dataset layout), ``fwstab_log`` (the paper's
raw counts log).

Each ``load_<fmt>(imu, **format options)`` parses with the matching :mod:`fwstab.io` reader and returns the
:class:`~fwstab.data.importers.core.FormatLog`; the user's options are applied by the core
(:func:`~fwstab.data.importers.core.load_recording`), except the one a reader needs to parse, which the
loader names as a keyword-only parameter. Nothing is written.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from fwstab.data.importers.core import FormatLog, PathLike, frame_size, need_path, yaml_safe
from fwstab.errors import InputError
from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO, WALKSNAIL_READOUT_S


def load_gcsv(imu: PathLike, *, orientation: str | None = None) -> FormatLog:
    """A Gyroflow ``.gcsv`` (orientation, readout and scales from its header). ``orientation``: the user's,
    which the reader takes (a header without one needs it)."""
    from fwstab.io.gcsv import read_gcsv

    need_path(imu, "imu", "gcsv")
    path = Path(imu)
    log = read_gcsv(path, orientation=orientation)
    header = {"gcsv_header": dict(log.metadata)}
    return FormatLog("gcsv", log.imu, path, log.orientation, "gcsv header", log.readout, extra=header)


def load_telemetry(imu: PathLike | None = None, *, video: PathLike | None = None) -> FormatLog:
    """IMU via ``telemetry-parser`` from ``imu``; ``video``: the user's, read instead when ``imu`` is None
    (e.g. a GoPro MP4 carries its IMU)."""
    from fwstab.io.telemetry import read_telemetry

    src = imu if imu is not None else video
    if src is None:
        raise InputError(None, "telemetry import needs video=<file> (or imu=<log telemetry-parser reads>)")
    path = Path(src)
    log = read_telemetry(path)
    known = f"known camera ({log.camera} {log.model})"
    extra = {"camera": log.camera, "model": log.model, **yaml_safe(log.metadata)}
    return FormatLog("telemetry", log.imu, path, log.orientation, known, extra=extra)


def load_deepfvs(
    imu: PathLike,
    *,
    video: PathLike | None = None,
    width: int | None = None,
    height: int | None = None,
    exposure_shift: float = -0.5,
    find_video: bool = True,
) -> FormatLog:
    """A DeepFVS clip folder (``imu`` = the folder). ``video``: the user's, which the reader needs (the
    dataset's pinhole camera, ``f = width / fov``, is built at its size); without one, the folder's only
    ``*.mp4`` when ``find_video``, else the camera is ``width x height`` (default 1920x1080, the DeepFVS
    loader's). The OIS log becomes the side file ``ois.csv``."""
    from fwstab.io.deepfvs import read_deepfvs

    need_path(imu, "imu", "deepfvs")
    folder = Path(imu)
    if video is None and find_video and folder.is_dir():
        mp4s = sorted(folder.glob("*.mp4"))
        if len(mp4s) == 1:
            video = mp4s[0]
    vid = Path(video) if video is not None else None
    size = frame_size(vid)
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
    return FormatLog(
        "deepfvs",
        log.imu,
        folder,
        log.orientation,
        "DeepFVS loader convention",
        log.readout,
        camera=log.camera,
        frame_times=log.frames,
        video=vid,
        extra=extra,
        side_files=side,
    )


def load_fwstab_log(
    imu: PathLike,
    *,
    orientation: str | None = None,
    columns: Sequence[str] | None = None,
    tscale: float | None = None,
    gscale: float | None = None,
    ascale: float | None = None,
) -> FormatLog:
    """The paper's raw counts log (:mod:`fwstab.io.fwstab_log`); camera default: the Walksnail Avatar Pro
    profile of SPEC 4 (readout 10.01 ms), orientation default: the paper's ``"yXZ"``. ``orientation``: the
    user's, which the reader takes (it checks the string before reading)."""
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
    source = "gcsv header" if log.metadata.get("format") == "gcsv" else "paper rig (yXZ)"
    layout = {"log_layout": yaml_safe({k: v for k, v in log.metadata.items() if k != "columns"})}
    return FormatLog(
        "fwstab_log",
        log.imu,
        path,
        log.orientation,
        source,
        log.readout,
        camera=WALKSNAIL_AVATAR_PRO,  # SPEC 4
        camera_readout=WALKSNAIL_READOUT_S,
        extra=layout,
    )

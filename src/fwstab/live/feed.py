"""The live app's inputs resolved into a :class:`~fwstab.live.run.LiveFeed`: a replay or a live feed.

- **Replay** (``source=`` a video file or a clip folder, ``imu=`` its log or nothing): loaded as ``fwstab
  stabilize`` loads it (:func:`fwstab.data.source.load_source`: the lens, readout, orientation and offset from
  the clip's ``meta.yaml`` or the keys, the frame times from ``frames.csv`` or the container), the log already
  in camera axes, padded to the video as the offline track is; frames and samples fed at their real pace with
  ``realtime=true`` (:mod:`fwstab.live.replay`), else as fast as the loop takes them.
- **Live** (anything else: a pipe, a URL, a device; or an IMU that is a socket, a device, ``-``,
  ``mavlink:...``): the source opened (:func:`fwstab.live.video.open_source`), the lens from ``lens=``
  (:func:`fwstab.data.importers.resolve_lens`: a Gyroflow profile, ``db:``, a dict; required), the readout
  from ``readout=`` or the profile, the IMU read as it arrives (:func:`open_imu`) in the axes ``orientation=``
  maps to the camera's (default ``XYZ``), the offset from ``time_offset=`` (default 0) until the sync has one.

``orientation=auto`` (either): the log or feed in its own axes, the buffer's orientation pending until the
start-up sync chooses it (:mod:`fwstab.live.sync`, :mod:`fwstab.live.track`).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import av

from fwstab.errors import InputError
from fwstab.live.imu import ImuBuffer, Reader, serial_stream, stream_reader, udp_reader
from fwstab.live.replay import imu_replay
from fwstab.live.run import LiveFeed
from fwstab.live.video import open_source, source_kind

#: ``orientation=`` chosen by the start-up sync
AUTO = "auto"


def is_replay(source: str, imu: str | None) -> bool:
    """A file or clip folder with its log (a file) or none: the replay."""
    p = Path(source)
    local = (p.is_file() or p.is_dir()) and source_kind(source) == "file"
    return local and (imu is None or Path(imu).is_file())


def open_imu(spec: str, buffer: ImuBuffer, mavlink: dict[str, Any] | None = None) -> Reader:
    """The reader thread of an ``imu=`` that is not a replayed log (:mod:`fwstab.live.imu`)."""
    if spec.startswith("udp://"):
        return udp_reader(spec, buffer)
    if spec.startswith("mavlink:"):
        from fwstab.live.mavlink import mavlink_reader

        return mavlink_reader(spec, buffer, **(mavlink or {}))
    if spec == "-":
        return stream_reader("stdin", sys.stdin.buffer, buffer)
    if spec.startswith("serial://") or spec.startswith("/dev/tty"):
        return stream_reader(spec, serial_stream(spec), buffer)
    p = Path(spec)
    if not p.exists():
        raise InputError(spec, "IMU input not found (udp://host:port, a serial device, -, mavlink:..., or a log file)")
    try:
        stream = open(p, "rb")  # closed by its reader: a fifo, a device, a log
    except OSError as err:
        raise InputError(p, f"cannot open the IMU input ({err.strerror or err})") from None
    return stream_reader(spec, stream, buffer)


def replay_feed(
    source: str,
    imu: str | None,
    *,
    lens: Any = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float | None = None,
    realtime: bool = False,
    stall_s: float = 2.0,
) -> LiveFeed:
    from fwstab.data.source import load_source

    auto = orientation == AUTO  # the log read in its own axes, the orientation left to the sync
    o = "XYZ" if auto else orientation
    src = load_source(source, imu=imu, lens=lens, orientation=o, readout=readout, time_offset=time_offset)
    if src.imu is None:
        raise InputError(source, "live needs an IMU log (imu=)")
    buffer = ImuBuffer(None if auto else "XYZ", name=str(src.imu_path))
    t0, t1 = float(src.t_start[0]), float(src.t_start[-1] + src.readout)
    log_imu = src.imu.padded_to(t0 - src.time_offset, t1 - src.time_offset)  # as Source.track pads it
    clock0 = time.monotonic() + 0.1 if realtime else None
    reader = imu_replay(log_imu, buffer, src.time_offset, t0, clock0, realtime)
    try:
        container = av.open(str(src.video))
    except (av.error.FFmpegError, OSError) as err:
        raise InputError(src.video, f"cannot open the video ({err})") from None
    return LiveFeed(
        container,
        src.camera,
        float(src.readout),
        buffer,
        [reader],
        float(src.time_offset),
        times=src.t_start,
        realtime=realtime,
        clock0=clock0,
        name=str(src.video),
        stall_s=stall_s,
    )


def live_feed(
    source: str,
    imu: str,
    *,
    lens: Any = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float | None = None,
    realtime: bool = False,
    stall_s: float = 2.0,
    source_format: str | None = None,
    mavlink: dict[str, Any] | None = None,
) -> LiveFeed:
    from fwstab.data.importers import CameraHint, resolve_lens
    from fwstab.geometry.camera import readout_problem

    if lens is None:
        raise InputError(None, "a live source needs lens=<Gyroflow lens profile .json | db:<file> | {model, fx, ...}>")
    buffer = ImuBuffer(None if orientation == AUTO else (orientation or "XYZ"), name=imu)
    reader = open_imu(imu, buffer, mavlink)  # bound before the video is opened: no early sample is lost
    container = None
    try:
        container = open_source(source, stall_s, source_format)
        cc = container.streams.video[0].codec_context
        fps = float(container.streams.video[0].average_rate or 0) or None
        camera, lens_ro, _ = resolve_lens(lens, (cc.width, cc.height), CameraHint(fps=fps))
        if camera is None:
            raise InputError(source, "the lens could not be resolved for this video (lens=)")
        ro = float(readout) if readout is not None else float(lens_ro or 0.0)
        problem = readout_problem(ro, fps)
        if problem is not None:
            raise InputError("readout", f"readout {ro:g} s {problem}")
    except BaseException:  # the IMU reader (its socket, device) and the source released
        reader.stop()
        if container is not None:
            container.close()
        raise
    return LiveFeed(
        container,
        camera,
        ro,
        buffer,
        [reader],
        float(time_offset or 0.0),
        realtime=realtime,
        name=source,
        stall_s=stall_s,
    )

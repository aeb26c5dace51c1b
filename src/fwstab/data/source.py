"""What the stabilize app reads: a clip folder (SPEC 3), or a bare video plus an IMU log and a lens.

Either way the result is a :class:`Source`: the video, its camera and rolling-shutter readout, every frame's
start time (video clock), the container's frame rate, and the IMU (camera axes, IMU clock) with its time
offset (``t_video = t_imu + time_offset``). A bare video becomes an in-memory :class:`~fwstab.data.Clip`
(nothing is written), so clip-based methods (``flow_only``, a trained model) take either input.

Frame times: ``frames.csv`` when the clip has one and it agrees with the container, else the container's
presentation timestamps (read from the packets, no decoding). Frame rate: the container's. A ``meta.yaml``
``fps`` that disagrees with it (by more than 0.5 %) is reported and ignored, and so is a ``frames.csv`` whose
spacing or length disagrees with the container.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from fwstab.data.clip import Clip, ClipMeta
from fwstab.data.importers.lens import lens_note
from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel, readout_problem
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import OrientationTrack
from fwstab.io.frames import FrameTimes
from fwstab.io.video import VideoInfo, container_frame_times, probe_video


@dataclass
class Source:
    clip: Clip
    video: Path
    camera: CameraModel
    readout: float
    t_start: np.ndarray  # (N,) every frame of the video, video clock
    fps: Fraction  # the container's
    info: VideoInfo
    imu: ImuData | None  # camera axes, IMU clock
    imu_path: Path | None
    time_offset: float
    notes: list[str] = field(default_factory=list)
    imu_raw: ImuData | None = None  # the log's own axes (for an orientation search), when it was read here
    orientation_known: bool = True  # False: no orientation was given and the format does not know it
    in_camera_stabilization: str | None = None  # what the file's metadata says (None: unknown; "off")
    readout_known: bool = True  # False: neither the log, the lens nor the user gave it (0 assumed until fitted)
    repaired_spans: tuple[tuple[float, float], ...] = ()  # video-clock spans whose gyro was repaired from the video
    unrepaired_spans: tuple[tuple[float, float], ...] = ()  # fault spans the repair could not vouch for (its estimate
    # kept: the rotation known only to more than its bound)
    flow_pairs: tuple[np.ndarray, np.ndarray] | None = (
        None  # the sync's measured pairs: first frame (M,), rotvec (M, 3)
    )
    sync_confidence: float | None = None  # the estimated offset's confidence (0..1); None: not estimated

    @property
    def n_frames(self) -> int:
        return len(self.t_start)

    def covered_frames(self, tolerance: float | None = None) -> tuple[int, int]:
        """``(start, stop)``: the frames whose whole readout ``[t_i, t_i + readout]`` the IMU spans, up to
        ``tolerance`` s at each end (default two IMU sample periods, as :meth:`ImuData.check_covers`)."""
        if self.imu is None:
            return 0, self.n_frames
        imu = self.imu
        tol = (2.0 / imu.rate_hz if len(imu) > 1 else 0.0) if tolerance is None else float(tolerance)
        lo = imu.t[0] + self.time_offset - tol
        hi = imu.t[-1] + self.time_offset + tol
        ok = (self.t_start >= lo) & (self.t_start + self.readout <= hi)
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return 0, 0
        return int(idx[0]), int(idx[-1]) + 1

    def coverage_message(self) -> str:
        imu = self.imu
        assert imu is not None
        a, b = imu.t[0] + self.time_offset, imu.t[-1] + self.time_offset
        need0, need1 = float(self.t_start[0]), float(self.t_start[-1] + self.readout)
        lo, hi = need1 - float(imu.t[-1]), need0 - float(imu.t[0])  # offsets under which the log would cover it
        how = (
            f"a time_offset in [{lo:.3f}, {hi:.3f}] s would cover it (now {self.time_offset:.3f} s)"
            if lo <= hi
            else f"the log is {lo - hi:.3f} s shorter than the video"
        )
        return (
            f"IMU log covers [{a:.3f}, {b:.3f}] s (video clock) but the video needs [{need0:.3f}, {need1:.3f}] s; "
            + how
        )

    def bridged(self, max_frames: int) -> tuple[Source, list[int]]:
        """``self`` with an IMU that misses at most ``max_frames`` frames at either end extended over them by
        holding the edge orientation (:meth:`ImuData.held_to`), and the frames bridged; unchanged (and no
        frames) when more are missing or nothing is."""
        a, b = self.covered_frames()
        n = self.n_frames
        if self.imu is None or (a, b) == (0, n) or b <= a or a > max_frames or n - b > max_frames:
            return self, []
        t0 = float(self.t_start[0]) - self.time_offset
        t1 = float(self.t_start[-1] + self.readout) - self.time_offset
        frames = list(range(a)) + list(range(b, n))
        return replace(self, imu=self.imu.held_to(t0, t1)), frames

    def track(self, start: int = 0, stop: int | None = None) -> OrientationTrack:
        """Gyro-integrated orientation over frames ``[start, stop)`` (ends padded by the tolerance)."""
        if self.imu is None:
            raise InputError(None, "this method needs an IMU log, and the input has none")
        stop = self.n_frames if stop is None else stop
        t0 = float(self.t_start[start]) - self.time_offset
        t1 = float(self.t_start[stop - 1] + self.readout) - self.time_offset
        return OrientationTrack.from_imu(self.imu.padded_to(t0, t1), self.time_offset)


def _check_fps(where: Any, meta_fps: float | None, rate: Fraction, notes: list[str]) -> None:
    if meta_fps is None or not rate:
        return
    if abs(float(meta_fps) - float(rate)) > 0.005 * float(rate):
        notes.append(
            f"{where}: fps {float(meta_fps):g} disagrees with the video container's {float(rate):.6g} fps; "
            "using the container's"
        )


def _frame_times(clip_dir: Path | None, video: Path, notes: list[str]) -> tuple[np.ndarray, Fraction]:
    pts, rate = container_frame_times(video)
    if clip_dir is None or not (clip_dir / "frames.csv").exists():
        return pts, rate
    from fwstab.data.clip import read_frames_csv

    ft = read_frames_csv(clip_dir / "frames.csv")
    if len(ft) != len(pts):
        notes.append(
            f"{clip_dir / 'frames.csv'}: {len(ft)} frames but the video has {len(pts)}; using the container's "
            "timestamps"
        )
        return pts, rate
    if len(pts) > 2 and rate:
        dt = float(np.median(np.diff(ft.t_start)))
        if abs(dt * float(rate) - 1.0) > 0.01:
            notes.append(
                f"{clip_dir / 'frames.csv'}: frame spacing {dt * 1e3:.3f} ms disagrees with the container's "
                f"{float(rate):.6g} fps; using the container's timestamps"
            )
            return pts, rate
    return ft.t_start, rate


def load_source(
    input: str | os.PathLike[str],
    *,
    imu: str | os.PathLike[str] | None = None,
    lens: Any = None,
    orientation: str | None = None,
    readout: float | None = None,
    time_offset: float | None = None,
    need_imu: bool = True,
    frames: str | os.PathLike[str] | None = None,
) -> Source:
    """A clip folder (``imu``/``lens`` must then be None; ``orientation``, ``readout`` and ``time_offset``
    override ``meta.yaml``), or a video file with ``imu`` (a plain ``t,gx,gy,gz[,ax,ay,az]`` csv in SI units,
    or a Gyroflow ``.gcsv``) and ``lens`` (Gyroflow lens-profile JSON, or a dict of intrinsics), read with
    :mod:`fwstab.data.importers` (nothing is written); without ``need_imu`` a bare video may come without
    ``imu`` (IMU-free methods), then ``Source.imu`` is None. ``frames``: with a plain csv ``imu``, a
    ``frame index, start time`` table on the log's clock (a phone's ``frames.csv``): the frames are timed by it,
    so the sync starts from the log's own clock however far it is from the container's."""
    path = Path(input)
    notes: list[str] = []
    if path.is_dir():
        if imu is not None or lens is not None or frames is not None:
            raise InputError(
                path, "a clip folder has its own imu.csv, camera and frames.csv: drop imu=, lens=, frames="
            )
        clip = Clip.load(path)
        meta = clip.meta
        changes: dict[str, Any] = {}
        if orientation is not None:
            changes["imu_orientation"] = str(orientation)
        if readout is not None:
            changes["readout"] = float(readout)
        if time_offset is not None:
            changes["time_offset"] = float(time_offset)
        if changes:
            clip = clip.with_meta(**changes)
            meta = clip.meta
        t_start, rate = _frame_times(path, clip.video_path, notes)
        _check_fps(path / "meta.yaml", meta.fps, rate, notes)
        if need_imu and not clip.has_imu:
            raise InputError(clip.imu_path, "IMU log not found (this method needs one; try method=flow_only)")
        imu_data = clip.imu() if clip.has_imu else None
        imu_path = clip.imu_path if clip.has_imu else None
        video = clip.video_path
        clip._cache["ft"] = FrameTimes(t_start)  # the frame times chosen above, for clip-based methods
    else:
        if not path.exists():
            raise InputError(path, "input not found (a clip folder, or a video with imu=<log> lens=<lens>)")
        flight = None
        if frames is not None and imu is None:
            raise InputError(Path(frames), "frames= times the frames of a log's clock: give the log too (imu=)")
        if imu is not None:
            flight = _load_flight(path, Path(imu), lens, orientation, readout, time_offset, frames)
        elif need_imu:  # a camera file with its own motion data (GoPro GPMF, Sony, Insta360, DJI, ...)
            flight = _load_embedded(path, lens, orientation, readout, time_offset)
        if flight is not None:
            camera, ro, orient = flight.camera, float(flight.readout), flight.orientation
            imu_data, imu_path, desc = (
                flight.imu.oriented(orient),
                flight.imu_path,
                f"{flight.format}: {flight.imu_path}",
            )
            imu_raw = flight.imu
            eis = flight.extra.get("in_camera_stabilization")
            readout_known = not str(flight.extra.get("readout_source", "")).startswith("unknown")
            orientation_known = not str(flight.extra.get("orientation_source", "")).startswith("default")
            lens_desc = str(flight.extra.get("camera_source") or "")
        else:
            from fwstab.data.importers import CameraHint, resolve_lens

            info0 = probe_video(path)
            camera, lens_ro, lens_desc = resolve_lens(
                "auto" if lens is None else lens, (info0.width, info0.height), CameraHint(fps=float(info0.fps) or None)
            )
            ro = float(readout) if readout is not None else float(lens_ro or 0.0)
            orient, imu_data, imu_path, desc = "XYZ", None, None, "video only"
            imu_raw, orientation_known, eis, readout_known = None, True, None, True
        note = lens_note(lens_desc)
        if note is not None:
            notes.append(f"{path}: {note}")
        if camera is None:
            raise InputError(
                path, "a lens is needed: lens=<Gyroflow lens profile .json> or lens={model, fx, fy, cx, cy, dist}"
            )
        t_start, rate = _frame_times(None, path, notes)
        if flight is not None and flight.frame_times is not None:  # the log's own frame times (frames=)
            t_start = np.asarray(flight.frame_times.t_start, dtype=np.float64)
        meta = ClipMeta(
            camera=camera,
            readout=ro,
            imu_orientation=orient,
            time_offset=float(time_offset or 0.0),
            fps=float(rate) if rate else None,
            video=path.name,
            source=desc,
        )
        video = path
        cache: dict[str, Any] = {"ft": FrameTimes(t_start)}
        if imu_data is not None:
            cache["imu"] = imu_data
        clip = Clip(path.parent, meta, cache)
    info = probe_video(video)
    cam = meta.camera
    if (cam.width, cam.height) != (info.width, info.height):
        raise InputError(
            video, f"the camera is for {cam.width}x{cam.height} but the video is {info.width}x{info.height}"
        )
    problem = readout_problem(float(meta.readout), float(rate) if rate else None)
    if problem is not None:
        if readout is not None:
            where = "readout"
        elif path.is_dir():
            where = path / "meta.yaml"
        else:
            where = lens if isinstance(lens, (str, os.PathLike)) and lens != "auto" else (imu or path)
        raise InputError(where, f"readout {meta.readout:g} s {problem}")
    if path.is_dir():
        # an imported clip whose import did not know its orientation / readout (meta.yaml's import block)
        # gets them chosen by the sync search / fitted, as a bare recording would (unless given now)
        imp = clip.meta.extra.get("import")
        imp = imp if isinstance(imp, dict) else {}
        eis = imp.get("in_camera_stabilization")
        orientation_known = orientation is not None or not str(imp.get("orientation_source", "")).startswith("default")
        readout_known = readout is not None or not str(imp.get("readout_source", "")).startswith("unknown")
        imu_raw = None
        if not orientation_known and clip.has_imu:
            from fwstab.data.clip import read_imu_csv

            imu_raw = read_imu_csv(clip.imu_path)
    return Source(
        clip,
        video,
        cam,
        float(meta.readout),
        t_start,
        rate,
        info,
        imu_data,
        imu_path,
        float(meta.time_offset),
        notes,
        imu_raw,
        orientation_known,
        None if eis is None else str(eis),
        readout_known,
    )


def _load_flight(video: Path, imu: Path, lens, orientation, readout, time_offset, frames=None):
    import functools

    from fwstab.data import importers

    probe_video(video)  # not a readable video at all: say that, not "no motion data"
    off = 0.0 if time_offset is None else float(time_offset)
    options = importers.RecordingOptions(
        video=video, lens=lens, orientation=orientation, readout=readout, time_offset=off
    )
    load = loader_for(imu)
    if frames is not None:
        if load is not importers.load_csv:
            raise InputError(Path(frames), f"frames= goes with a plain t,gx,gy,gz csv log, not {imu.name}")
        load = functools.partial(importers.load_csv, frames=frames)
    return importers.load_recording(load, imu, options)


#: logs read through telemetry-parser (Betaflight blackbox, ArduPilot, camera files with motion data)
TELEMETRY_SUFFIXES = (".bbl", ".bfl", ".bin", ".log", ".mp4", ".mov", ".insv", ".360", ".braw", ".mxf")


def loader_for(imu: Path):
    """The importer for an ``imu=`` log by its name: ``.gcsv``; a plain ``t,gx,gy,gz`` ``.csv`` (a Betaflight
    blackbox ``.csv`` export goes through telemetry-parser); blackbox / ArduPilot logs and camera files
    through telemetry-parser."""
    from fwstab.data import importers

    suffix = imu.suffix.lower()
    if suffix == ".gcsv":
        return importers.load_gcsv
    if suffix in TELEMETRY_SUFFIXES:
        return importers.load_telemetry
    if suffix == ".csv" and _is_blackbox_csv(imu):
        return importers.load_telemetry
    return importers.load_csv


def _is_blackbox_csv(path: Path) -> bool:
    try:
        with open(path, errors="replace") as f:
            head = f.read(4096)
    except OSError:
        return False
    return '"Product","Blackbox' in head or "gyroADC[0]" in head


class NoMotionDataError(InputError):
    """A bare video given without ``imu=`` carries no motion data telemetry-parser reads; ``reason`` is the
    reader's own one-line problem."""

    def __init__(self, video: Path, reason: str) -> None:
        self.reason = reason
        super().__init__(
            video,
            f"no imu= given and the video carries no motion data telemetry-parser reads ({reason}): pass "
            "imu=<log> (.gcsv, blackbox, plain csv) or use method=flow_only",
        )


def _load_embedded(video: Path, lens, orientation, readout, time_offset):
    """The motion data a camera file carries itself (telemetry-parser), as a recording of that video."""
    from fwstab.data import importers

    probe_video(video)  # not a readable video at all: say that, not "no motion data"
    off = 0.0 if time_offset is None else float(time_offset)
    options = importers.RecordingOptions(
        video=video, lens=lens, orientation=orientation, readout=readout, time_offset=off
    )
    try:
        return importers.load_recording(importers.load_telemetry, None, options)
    except InputError as err:
        raise NoMotionDataError(video, err.problem) from None

"""One clip of the dataset layout (SPEC 3): video, IMU, frame times, camera and meta, ground truth.

```
clips/<id>/video.mp4     any container PyAV reads (``meta.yaml: video`` names another file)
clips/<id>/imu.csv       t,gx,gy,gz[,ax,ay,az]: seconds, rad/s, m/s^2
clips/<id>/frames.csv    frame,t_start[,exposure][,readout] (optional; else the container's timestamps)
clips/<id>/meta.yaml     camera, readout, imu_orientation, time_offset, fps, category, source, ...
clips/<id>/gt/           synthetic clips: trajectory.npz (true and intended orientation), masks/
```

Conventions stated once here and relied on everywhere:

- ``imu.csv`` axes become camera axes by ``meta.imu_orientation`` (a Gyroflow string, "XYZ" when the file is
  already in camera axes; importers record the mapping rather than rewrite the samples, so a later sync can
  correct it in ``meta.yaml`` alone);
- ``meta.time_offset`` moves IMU time onto the video clock: ``t_video = t_imu + time_offset``; a log whose
  clock drifts or steps has ``meta.clock`` instead (:class:`~fwstab.imu.clock.ClockModel`, ``time_offset`` 0):
  :meth:`Clip.imu` then returns the samples already on the video clock;
- frames are streamed (:meth:`Clip.frames`), never loaded whole.
"""

from __future__ import annotations

import csv
import io
import math
import os
import warnings
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel, camera_from_dict, readout_problem
from fwstab.imu.axes import parse_orientation
from fwstab.imu.clock import ClockModel, to_video_clock
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import OrientationTrack
from fwstab.io.atomic import only_names
from fwstab.io.frames import FrameTimes
from fwstab.io.safety import check_member, load_yaml, loadtxt_problem, read_text
from fwstab.io.video import VideoInfo, iter_frames, iter_luma, probe_video

IMU_COLUMNS = ("t", "gx", "gy", "gz", "ax", "ay", "az")


# ----------------------------------------------------------------------------------------------- imu.csv
def read_imu_csv(path: str | os.PathLike[str]) -> ImuData:
    """Read and validate an ``imu.csv`` (header ``t,gx,gy,gz[,ax,ay,az]``)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "IMU log not found")
    try:
        with open(path, newline="") as f:
            header = f.readline().strip()
            if not header:
                raise InputError(path, "IMU log is empty")
            cols = [c.strip() for c in header.split(",")]
            if cols[:4] != list(IMU_COLUMNS[:4]) or cols not in (list(IMU_COLUMNS[:4]), list(IMU_COLUMNS)):
                raise InputError(path, f"IMU header must be t,gx,gy,gz[,ax,ay,az], got {header[:60]!r}")
            try:
                with warnings.catch_warnings():  # "input contained no data": reported below as header only
                    warnings.simplefilter("ignore", UserWarning)
                    data = np.loadtxt(f, delimiter=",", ndmin=2, dtype=np.float64)
            except UnicodeDecodeError:
                raise
            except ValueError as err:
                raise InputError(path, f"unparsable IMU row ({loadtxt_problem(err)})") from None
    except UnicodeDecodeError as err:
        raise InputError(path, f"not a text file (undecodable bytes at offset {err.start})") from None
    except OSError as err:
        raise InputError(path, f"cannot read it ({err.strerror or err})") from None
    if data.size == 0:
        raise InputError(path, "IMU log is empty (header only)")
    if data.shape[1] != len(cols):
        raise InputError(path, f"IMU rows have {data.shape[1]} columns, header has {len(cols)}")
    imu = ImuData(data[:, 0], data[:, 1:4], data[:, 4:7] if data.shape[1] == 7 else None)
    return imu.validate(path)


def write_imu_csv(path: str | os.PathLike[str], imu: ImuData) -> None:
    cols = IMU_COLUMNS if imu.accel is not None else IMU_COLUMNS[:4]
    arrs = [imu.t[:, None], imu.gyro] + ([imu.accel] if imu.accel is not None else [])
    data = np.concatenate(arrs, axis=1)
    fmt = ["%.9f"] + ["%.9g"] * (data.shape[1] - 1)
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt=fmt)


# -------------------------------------------------------------------------------------------- frames.csv
def read_frames_csv(path: str | os.PathLike[str]) -> FrameTimes:
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "frames.csv not found")
    rows = list(csv.DictReader(io.StringIO(read_text(path))))
    if not rows:
        raise InputError(path, "frames.csv is empty")
    if "t_start" not in rows[0] or "frame" not in rows[0]:
        raise InputError(path, f"frames.csv needs columns frame,t_start, got {list(rows[0])}")
    try:
        idx = np.array([int(r["frame"]) for r in rows])
        t = np.array([float(r["t_start"]) for r in rows])
        exp = np.array([float(r["exposure"]) for r in rows]) if "exposure" in rows[0] else None
        ro = np.array([float(r["readout"]) for r in rows]) if "readout" in rows[0] else None
    except (TypeError, ValueError) as err:
        raise InputError(path, f"unparsable row ({err})") from None
    if not np.array_equal(idx, np.arange(len(idx))):
        raise InputError(path, "frame column must be 0, 1, 2, ... without gaps")
    if not np.isfinite(t).all():
        raise InputError(path, "NaN in t_start")
    if (np.diff(t) <= 0).any():
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise InputError(path, f"frame times are not increasing at frame {k + 1}")
    return FrameTimes(t, exp, ro)


def write_frames_csv(path: str | os.PathLike[str], ft: FrameTimes) -> None:
    cols = (
        ["frame", "t_start"]
        + (["exposure"] if ft.exposure is not None else [])
        + (["readout"] if ft.readout is not None else [])
    )
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for i in range(len(ft)):
            row = [i, f"{ft.t_start[i]:.9f}"]
            if ft.exposure is not None:
                row.append(f"{ft.exposure[i]:.9g}")
            if ft.readout is not None:
                row.append(f"{ft.readout[i]:.9g}")
            w.writerow(row)


# --------------------------------------------------------------------------------------------- meta.yaml
@dataclass(frozen=True)
class ClipMeta:
    """``meta.yaml``. ``camera`` is a :class:`CameraModel` for the video's resolution; ``readout`` is the
    rolling-shutter frame readout in seconds (0 = global shutter)."""

    camera: CameraModel
    readout: float = 0.0
    imu_orientation: str = "XYZ"
    time_offset: float = 0.0
    fps: float | None = None
    category: str = "unknown"
    source: str = ""
    licence: str = ""
    video: str = "video.mp4"
    clock: ClockModel | None = None  # drift / steps of imu.csv's clock (time_offset 0 then); None: constant
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["camera"] = self.camera.to_dict()
        if self.clock is None:
            d.pop("clock")
        else:
            d["clock"] = self.clock.to_dict()
        extra = d.pop("extra")
        d.update({k: v for k, v in extra.items() if k not in d})  # fields win over same-named extras
        return d


_META_KEYS = {f for f in ClipMeta.__dataclass_fields__ if f != "extra"}


def meta_from_dict(d: dict[str, Any], path: str | os.PathLike[str] | None = None) -> ClipMeta:
    d = dict(d or {})
    if "camera" not in d:
        raise InputError(path, "meta has no 'camera' (intrinsics + distortion, or lens_profile: <json>)")
    cam = d.pop("camera")
    try:
        if isinstance(cam, dict) and "lens_profile" in cam:
            from fwstab.io.lens_profile import read_lens_profile

            base = Path(path).parent if path is not None else Path(".")
            prof = read_lens_profile(base / cam["lens_profile"])
            camera = prof.camera
            if "width" in cam and "height" in cam:
                w, h = int(cam["width"]), int(cam["height"])
                if abs(w / h - camera.width / camera.height) > 0.01:
                    raise ValueError(
                        f"lens profile is {camera.width}x{camera.height}; {w}x{h} has another aspect ratio"
                    )
                camera = camera.scaled(w, h)
            d.setdefault("readout", prof.readout)
        else:
            camera = camera_from_dict(cam)
    except ValueError as err:
        raise InputError(path, f"camera: {err}") from None
    orient = str(d.get("imu_orientation", "XYZ"))
    try:
        parse_orientation(orient)
    except ValueError as err:
        raise InputError(path, str(err)) from None
    known = {k: d.pop(k) for k in list(d) if k in _META_KEYS}
    if known.get("clock") is not None:
        known["clock"] = ClockModel.from_dict(known["clock"], path)
        if float(known.get("time_offset") or 0.0) != 0.0:
            raise InputError(path, "a clock model and a non-zero time_offset: the clock's offsets include it")
    for key in ("readout", "time_offset", "fps"):
        if key in known and (key != "fps" or known[key] is not None):
            try:
                v = float(known[key] if known[key] is not None else 0.0)
            except (TypeError, ValueError):
                raise InputError(path, f"{key} must be a number, got {known[key]!r}") from None
            if not math.isfinite(v):
                raise InputError(path, f"{key} is not a finite number")
            known[key] = v
    if known.get("fps") is not None and known["fps"] <= 0:
        raise InputError(path, f"fps must be positive, got {known['fps']:g}")
    problem = readout_problem(known.get("readout", 0.0), known.get("fps"))
    if problem is not None:
        raise InputError(path, f"readout {known['readout']:g} s {problem}")
    return ClipMeta(camera=camera, extra=d, **known)


def read_meta(path: str | os.PathLike[str]) -> ClipMeta:
    path = Path(path)
    if not path.exists():
        raise InputError(path, "meta.yaml not found")
    d = load_yaml(path)
    if not isinstance(d, dict):
        raise InputError(path, "meta.yaml must be a mapping")
    return meta_from_dict(d, path)


def write_meta(path: str | os.PathLike[str], meta: ClipMeta) -> None:
    Path(path).write_text(yaml.safe_dump(meta.to_dict(), sort_keys=False))


# -------------------------------------------------------------------------------------------------- Clip
@dataclass(frozen=True)
class GroundTruth:
    """Synthetic ground truth: true and intended camera orientation sampled densely on the video clock
    (slerp between samples is exact to the renderer's own sampling), the true IMU time offset
    (``t_video = t_imu + time_offset``), and per-frame foreground masks when rendered."""

    t: np.ndarray
    q_true: np.ndarray
    q_intended: np.ndarray
    time_offset: float
    masks_dir: Path | None
    info: dict[str, Any]

    def true_track(self) -> OrientationTrack:
        return OrientationTrack(self.t, self.q_true)

    def intended_track(self) -> OrientationTrack:
        return OrientationTrack(self.t, self.q_intended)

    def mask(self, frame: int) -> np.ndarray | None:
        """Boolean foreground mask of a frame (None when the clip has no moving objects)."""
        if self.masks_dir is None:
            return None
        import cv2

        p = self.masks_dir / f"{frame:06d}.png"
        img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise InputError(p, "missing or unreadable mask")
        return img > 127


@dataclass(frozen=True)
class Clip:
    """A clip folder. Load with :meth:`Clip.load`; every accessor reads lazily."""

    dir: Path
    meta: ClipMeta
    _cache: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Clip:
        d = Path(path)
        if not d.is_dir():
            raise InputError(d, "clip folder not found")
        meta = read_meta(d / "meta.yaml")
        video = check_member(d, meta.video, d / "meta.yaml")
        if not video.exists():
            raise InputError(video, "video file not found")
        return cls(d, meta)

    @property
    def id(self) -> str:
        return self.dir.name

    def with_imu(self, imu: ImuData, meta: ClipMeta | None = None) -> Clip:
        """This clip serving ``imu`` (a log repaired from the video, or moved onto the video clock, with its
        ``meta``) instead of what its ``imu.csv`` gives; :attr:`imu_derived` then says so."""
        return Clip(self.dir, self.meta if meta is None else meta, {**self._cache, "imu": imu, "imu_derived": True})

    @property
    def imu_derived(self) -> bool:
        """Whether :meth:`imu` is a log made in memory (:meth:`with_imu`), not its ``imu.csv`` as loaded: what is
        computed from it belongs to this run, never to the dataset's cache."""
        return bool(self._cache.get("imu_derived", False))

    @property
    def video_path(self) -> Path:
        return self.dir / self.meta.video

    @property
    def imu_path(self) -> Path:
        return self.dir / "imu.csv"

    @property
    def has_imu(self) -> bool:
        return self.imu_path.exists()

    @property
    def camera(self) -> CameraModel:
        return self.meta.camera

    def video_info(self) -> VideoInfo:
        if "info" not in self._cache:
            self._cache["info"] = probe_video(self.video_path)
        return self._cache["info"]

    def imu(self) -> ImuData:
        """IMU samples in camera axes (``imu_orientation`` applied), IMU clock (no offset applied); with a
        ``meta.clock`` model on the video clock instead (:func:`fwstab.imu.clock.to_video_clock`)."""
        if "imu" not in self._cache:
            imu = read_imu_csv(self.imu_path).oriented(self.meta.imu_orientation)
            self._cache["imu"] = imu if self.meta.clock is None else to_video_clock(imu, self.meta.clock)
        return self._cache["imu"]

    def frame_times(self) -> FrameTimes:
        """From ``frames.csv`` when present, else the container's presentation timestamps."""
        if "ft" not in self._cache:
            p = self.dir / "frames.csv"
            if p.exists():
                ft = read_frames_csv(p)
            else:
                ts = [t for _, t, _ in iter_frames(self.video_path, fmt="gray")]
                ft = FrameTimes(np.asarray(ts, dtype=np.float64))
            self._cache["ft"] = ft
        return self._cache["ft"]

    @property
    def n_frames(self) -> int:
        return len(self.frame_times())

    def frames(self, fmt: str = "bgr24", start: int = 0, stop: int | None = None) -> Iterator[np.ndarray]:
        """Stream frames (uint8, ``fmt`` a PyAV pixel format)."""
        for _, _, img in iter_frames(self.video_path, fmt=fmt, start=start, stop=stop):
            yield img

    def gray_frames(self, size: tuple[int, int] | None = None, stop: int | None = None) -> Iterator[np.ndarray]:
        """The first ``stop`` frames as gray uint8, resized to ``size = (w, h)``: ``frames(fmt="gray")`` bit for
        bit before the resize, decoded and resized ahead in a thread (:func:`fwstab.io.video.iter_luma`)."""
        return iter_luma(self.video_path, size, stop)

    def video_span(self) -> tuple[float, float]:
        """``[first row of the first frame, last row of the last frame]`` on the video clock."""
        t = self.frame_times().t_start
        return float(t[0]), float(t[-1] + self.meta.readout)

    def orientation_track(self, time_offset: float | None = None, check_coverage: bool = True) -> OrientationTrack:
        """Camera orientation integrated from the gyro (orientation string and time offset applied).

        With ``check_coverage`` the IMU must span the video (up to two sample periods at each end, which are
        then filled by holding the end readings); otherwise :class:`InputError` names ``imu.csv``."""
        off = self.meta.time_offset if time_offset is None else float(time_offset)
        imu = self.imu()
        if check_coverage:
            t0, t1 = self.video_span()
            imu.check_covers(t0 - off, t1 - off, self.imu_path)
            imu = imu.padded_to(t0 - off, t1 - off)
        return OrientationTrack.from_imu(imu, off)

    def row_orientations(self, rows: np.ndarray | None = None, track: OrientationTrack | None = None) -> np.ndarray:
        """Real camera orientation ``(N, R, 4)`` per frame and row (default all rows)."""
        track = self.orientation_track() if track is None else track
        ft = self.frame_times()
        return track.per_frame_rows(ft.t_start, self.camera.height, self.meta.readout, rows)

    @property
    def has_gt(self) -> bool:
        return (self.dir / "gt" / "trajectory.npz").exists()

    def gt(self) -> GroundTruth:
        p = self.dir / "gt" / "trajectory.npz"
        if not p.exists():
            raise InputError(p, "clip has no ground truth")
        z = np.load(p, allow_pickle=False)
        info_p = self.dir / "gt" / "info.yaml"
        info = load_yaml(info_p) if info_p.exists() else {}
        masks = self.dir / "gt" / "masks"
        return GroundTruth(
            z["t"],
            z["q_true"],
            z["q_intended"],
            float(z["time_offset"]),
            masks if masks.is_dir() else None,
            info,
        )

    def with_meta(self, **changes: Any) -> Clip:
        return Clip(self.dir, replace(self.meta, **changes))


CLIP_FILES = frozenset({"meta.yaml", "imu.csv", "frames.csv", "gt"})


def is_replaceable_clip(folder: Path) -> bool:
    """Whether ``folder`` is a clip folder that a clip writer may replace (``overwrite=true``): it has a
    readable ``meta.yaml`` and holds nothing but the clip layout (meta.yaml, imu.csv, frames.csv, gt/ and the
    video meta.yaml names); any other file in it is the user's and keeps the folder."""
    try:
        video = read_meta(folder / "meta.yaml").video
    except InputError:
        return False
    return only_names(CLIP_FILES | {video}, "meta.yaml")(folder)


def write_clip(
    out_dir: str | os.PathLike[str],
    meta: ClipMeta,
    imu: ImuData | None,
    video: str | os.PathLike[str] | None = None,
    frame_times: FrameTimes | None = None,
    overwrite: bool = False,
) -> Path:
    """Write a clip folder atomically (into a temporary folder renamed at the end).

    ``video`` is an existing file that is hard-linked (or copied, when linking fails) into the clip as
    ``meta.video``; the source is never modified. Returns the clip folder.
    """
    import shutil

    from fwstab.io.atomic import atomic_dir
    from fwstab.io.safety import check_not_inputs

    out_dir = Path(out_dir)
    if video is not None:
        check_not_inputs([out_dir], [video])
    with atomic_dir(out_dir, overwrite=overwrite, replaceable=is_replaceable_clip) as tmp:
        if video is not None:
            src = Path(video)
            if not src.exists():
                raise InputError(src, "video file not found")
            dst = tmp / meta.video
            try:
                os.link(src, dst)
            except OSError:
                shutil.copy2(src, dst)
        if imu is not None:
            write_imu_csv(tmp / "imu.csv", imu)
        if frame_times is not None:
            write_frames_csv(tmp / "frames.csv", frame_times)
        write_meta(tmp / "meta.yaml", meta)
    return out_dir

"""The DeepFVS dataset layout (googleinterns/deep-stabilization, "Deep Online Fused Video Stabilization").

One clip is a folder with (``<id>`` e.g. ``144425_189635``)::

    gyro_log_<id>.txt          t_us  wx  wy  wz  t2_us  frame_id      (space separated, ~205 Hz, rad/s)
    frame_timestamps_<id>.txt  t_ns  exposure_ns  iso  readout_ns  ois_t_ns  zoom  frame_id
    ois_log_<id>.txt           frame_id  ois_x  ois_y  t_ns          (OIS shift, px of the 4032-wide array)
    calib.txt                  JSON: rs_time_us, cam_time_delay_us, video_timestamp_offset, fov
    *.mp4                      the video (absent in the shared sample)

Interpretation (checked against the sample and the authors' loader ``dvs/gyro/gyro_io.py``):

- **Clock.** ``t_us * 1000`` and ``t_ns`` are the same (boot) clock: the gyro starts 3.9 ms after the first
  frame's timestamp and ends 11 ms after the last one. All times returned here are seconds relative to
  frame 0's start (``metadata['clock_origin_ns']`` keeps the origin), so frame 0 starts at 0 as the video's
  first frame does.
- **Frame times.** The loader shifts each frame timestamp by half the exposure (``t_ns - exposure_ns / 2``)
  and reads row ``i`` of a frame at that time plus ``i / (rows - 1) * readout_ns``; ``t_start`` follows it
  (``exposure_shift=-0.5``; pass 0 for the raw timestamps). Exposure and readout per frame are kept in
  :class:`FrameTimes` (seconds).
- **Axes.** The loader feeds ``(wy, wx, wz)`` (x and y swapped) into ``R_t = exp(w dt) R_{t-1}``, with ``R``
  mapping reference rays into the camera frame of its ``K R`` projection (OpenCV pixel axes). In SPEC 2
  terms (``dq/dt = q ⊗ (0, ω)``, camera-to-world ``q``) that is ``ω_camera = -(wy, wx, wz)``: orientation
  ``"yxz"`` (a proper rotation). It is also what Android's sensor frame gives for a phone held in landscape
  with its top to the left (camera right = -y, down = -x, forward = -z). :class:`ImuData` keeps the raw
  ``(wx, wy, wz)``.
- **Camera.** Pinhole, no distortion, focal ``width / fov`` for both axes, principal point at the image
  centre ``((width - 1) / 2, (height - 1) / 2)`` (the loader's ``GetIntrinsics``); the loader's default
  frame is 1920x1080. OIS shifts the principal point by ``ois_x / 4032 * width, ois_y / 2272 * height``
  (the loader's crop-window normalization): :meth:`OisSamples.principal_point_shift`.
- **Readout.** ``calib.txt: rs_time_us`` (15980 us in the sample; ``readout_ns`` per frame agrees).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.camera import PinholeCamera
from fwstab.imu.data import ImuData
from fwstab.io.frames import FrameTimes
from fwstab.io.safety import loadtxt_problem

#: SPEC 2 orientation string of the DeepFVS gyro axes (see the module docstring).
DEEPFVS_ORIENTATION = "yxz"
OIS_CROP_WINDOW = (4032.0, 2272.0)  # the loader's crop_window_width / crop_window_height (active-array px)


@dataclass(frozen=True)
class OisSamples:
    """OIS lens shift samples: ``t`` (s, the gyro's clock), ``shift`` (N, 2) in px of the active array."""

    t: np.ndarray
    shift: np.ndarray
    frame_id: np.ndarray

    def principal_point_shift(self, width: int, height: int) -> np.ndarray:
        """Principal-point shift in pixels of a ``width x height`` frame (the DeepFVS loader's rule)."""
        return self.shift / np.asarray(OIS_CROP_WINDOW) * np.asarray([width, height], dtype=float)


@dataclass(frozen=True)
class DeepFvsLog:
    imu: ImuData  # raw (wx, wy, wz), rad/s, seconds from frame 0
    frames: FrameTimes  # seconds, same clock
    readout: float  # s
    camera: PinholeCamera | None  # None when calib.txt has no fov
    ois: OisSamples | None
    orientation: str = DEEPFVS_ORIENTATION
    fov: float | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def fps(self) -> float:
        return float(1.0 / np.median(np.diff(self.frames.t_start)))


def _one(folder: Path, pattern: str, required: bool = True) -> Path | None:
    found = sorted(folder.glob(pattern))
    if not found:
        if required:
            raise InputError(folder, f"no {pattern} in the DeepFVS folder")
        return None
    if len(found) > 1:
        raise InputError(folder, f"several {pattern} files ({', '.join(p.name for p in found)}); one clip per folder")
    return found[0]


def _table(path: Path, min_cols: int) -> np.ndarray:
    if path.stat().st_size == 0:
        raise InputError(path, "file is empty")
    try:
        a = np.loadtxt(path, ndmin=2, dtype=np.float64)
    except ValueError as err:
        raise InputError(path, f"unparsable row ({loadtxt_problem(err)})") from None
    if a.size == 0:
        raise InputError(path, "file has no rows")
    if a.shape[1] < min_cols:
        raise InputError(path, f"expected at least {min_cols} columns, got {a.shape[1]}")
    if not np.isfinite(a).all():
        r = int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])
        raise InputError(path, f"NaN/inf value in row {r + 1}")
    return a


def camera_from_fov(fov: float, width: int, height: int) -> PinholeCamera:
    """The DeepFVS pinhole camera: ``f = width / fov``, centre ``((w - 1) / 2, (h - 1) / 2)``."""
    f = width / float(fov)
    return PinholeCamera(int(width), int(height), f, f, 0.5 * (width - 1), 0.5 * (height - 1))


def read_deepfvs(
    folder: str | os.PathLike[str],
    width: int | None = 1920,
    height: int | None = 1080,
    exposure_shift: float = -0.5,
) -> DeepFvsLog:
    """Read one DeepFVS clip folder (see the module docstring for every convention)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(folder, "DeepFVS clip folder not found")
    gyro_p = _one(folder, "gyro_log_*.txt")
    frames_p = _one(folder, "frame_timestamps_*.txt")
    ois_p = _one(folder, "ois_log_*.txt", required=False)
    calib_p = folder / "calib.txt"
    assert gyro_p is not None and frames_p is not None

    fr = _table(frames_p, 4)
    t_ns = fr[:, 0]
    exposure = fr[:, 1] * 1e-9
    readout_rows = fr[:, 3] * 1e-9
    t_start_ns = t_ns + exposure_shift * fr[:, 1]
    dt = np.diff(t_start_ns)
    if (dt <= 0).any():
        k = int(np.flatnonzero(dt <= 0)[0])
        raise InputError(frames_p, f"frame timestamps are not increasing at row {k + 2}")
    origin = float(t_start_ns[0])
    frames = FrameTimes((t_start_ns - origin) * 1e-9, exposure, readout_rows)

    g = _table(gyro_p, 4)
    imu = ImuData((g[:, 0] * 1e3 - origin) * 1e-9, g[:, 1:4]).validate(gyro_p)

    ois = None
    if ois_p is not None:
        o = _table(ois_p, 4)
        ois = OisSamples((o[:, 3] - origin) * 1e-9, o[:, 1:3], o[:, 0].astype(np.int64))

    calib: dict[str, Any] = {}
    if calib_p.exists():
        try:
            calib = json.loads(calib_p.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise InputError(calib_p, f"invalid JSON ({err})") from None
        if not isinstance(calib, dict):
            raise InputError(calib_p, "calib.txt must be a JSON object")
    readout = float(np.median(readout_rows))
    if "rs_time_us" in calib:
        try:
            readout = float(calib["rs_time_us"]) * 1e-6
        except (TypeError, ValueError):
            raise InputError(calib_p, f"rs_time_us must be a number, got {calib['rs_time_us']!r}") from None
    if readout < 0:
        raise InputError(calib_p, f"negative rolling-shutter time {readout}")
    fov = None
    camera = None
    if calib.get("fov") is not None:
        try:
            fov = float(calib["fov"])
        except (TypeError, ValueError):
            raise InputError(calib_p, f"fov must be a number, got {calib['fov']!r}") from None
        if not fov > 0:
            raise InputError(calib_p, f"fov must be positive, got {fov}")
        if width is not None and height is not None:
            camera = camera_from_fov(fov, width, height)
    meta = {
        "clock_origin_ns": origin,
        "exposure_shift": exposure_shift,
        "gyro_t2": (g[:, 4] * 1e3 - origin) * 1e-9 if g.shape[1] > 4 else None,
        "gyro_frame_id": g[:, 5].astype(np.int64) if g.shape[1] > 5 else None,
        "frame_id": fr[:, 6].astype(np.int64) if fr.shape[1] > 6 else None,
        "iso": fr[:, 2],
        "calib": calib,
        "files": {"gyro": gyro_p.name, "frames": frames_p.name, "ois": ois_p.name if ois_p else None},
    }
    return DeepFvsLog(imu=imu, frames=frames, readout=readout, camera=camera, ois=ois, fov=fov, metadata=meta)

"""Gyroflow lens profiles (JSON) -> :class:`~fwstab.geometry.camera.CameraModel`.

A Gyroflow lens profile (``gyroflow/lens_profiles`` on GitHub; written by Gyroflow's lens calibrator) holds:

- ``calib_dimension: {w, h}`` — the resolution the intrinsics are for;
- ``fisheye_params: {camera_matrix: 3x3, distortion_coeffs: [...]}`` — despite its name the block holds the
  coefficients of whatever ``distortion_model`` says (Gyroflow >= 1.5); older profiles carry
  ``use_opencv_fisheye: true`` (and, for a pinhole calibration, ``use_opencv_standard: true`` with its
  numbers in ``calib_params``);
- ``distortion_model`` (optional): ``opencv_fisheye`` (the default when absent) or ``opencv_standard``
  (pinhole with OpenCV's ``k1, k2, p1, p2[, k3]``); other Gyroflow models (``poly3``, ``poly5``, ``ptlens``,
  ``insta360``, ``sony``, ...) are refused with a clear error;
- ``frame_readout_time`` (ms, optional; ``null`` or absent = unknown, read as 0 = global shutter) and
  ``frame_readout_direction`` (newer profiles; only top-to-bottom is supported, SPEC 2);
- ``camera_brand``, ``camera_model``, ``lens_model``, ``camera_setting``, ``name``, ``note``: descriptive;
- ``crop`` (optional): a sensor crop factor; Gyroflow divides the focal lengths by it, and so do we;
- ``asymmetrical`` (optional): when false (the default) Gyroflow itself ignores the calibrated principal point
  and uses the image centre. We keep the calibrated ``cx, cy`` by default (``principal_point="calibrated"``,
  which is what SPEC 4 quotes for the Walksnail profile); ``principal_point="gyroflow"`` reproduces Gyroflow's
  rule (``cx, cy = w / 2, h / 2`` taken literally, as its code does, unless ``asymmetrical``).

Intrinsics, distortion and readout must be those of a real lens (:func:`fwstab.geometry.camera.implausibility`,
:func:`~fwstab.geometry.camera.readout_problem` against the profile's ``fps``): else one line naming the key.

Intrinsics are returned for ``calib_dimension``; use :meth:`CameraModel.scaled` for another resolution of the
same aspect ratio.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel, FisheyeCamera, PinholeCamera, implausibility, readout_problem
from fwstab.io.safety import unreadable

SUPPORTED_MODELS = ("opencv_fisheye", "opencv_standard")


@dataclass(frozen=True)
class LensProfile:
    """A parsed lens profile: ``camera`` at ``calib_dimension``, ``readout`` in seconds (0 when unknown)."""

    camera: CameraModel
    readout: float
    name: str
    raw: dict[str, Any] = field(repr=False)


def _num(path: Path, value: Any, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(path, f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(path, f"{what} is not finite ({value!r})")
    return v


def _params_block(path: Path, d: dict[str, Any], model: str) -> dict[str, Any]:
    """The block holding camera_matrix / distortion_coeffs for ``model``."""
    if model == "opencv_standard" and d.get("use_opencv_standard") and isinstance(d.get("calib_params"), dict):
        blk = d["calib_params"]
        if blk.get("camera_matrix"):
            return blk
    blk = d.get("fisheye_params")
    if not isinstance(blk, dict):
        raise InputError(path, "lens profile has no 'fisheye_params' block (camera_matrix, distortion_coeffs)")
    return blk


def _model_name(path: Path, d: dict[str, Any]) -> str:
    model = d.get("distortion_model")
    if model is None:
        if d.get("use_opencv_standard") and not d.get("use_opencv_fisheye", False):
            return "opencv_standard"
        return "opencv_fisheye"
    model = str(model).strip().lower()
    if model not in SUPPORTED_MODELS:
        raise InputError(
            path, f"distortion_model {model!r} is not supported (supported: {', '.join(SUPPORTED_MODELS)})"
        )
    return model


def profile_fps(path: Path, d: dict[str, Any]) -> float | None:
    """The frame rate a profile was calibrated at (``fps``), None when it gives none (or 0)."""
    v = d.get("fps")
    if v is None:
        return None
    f = _num(path, v, "fps")
    if f < 0:
        raise InputError(path, f"fps must be >= 0, got {v!r}")
    return f or None


def lens_profile_from_dict(
    d: dict[str, Any], path: str | os.PathLike[str] | None = None, principal_point: str = "calibrated"
) -> LensProfile:
    """Parse an already-loaded profile dict (``path`` only names the source in errors)."""
    p = Path(path) if path is not None else Path("<lens profile>")
    if not isinstance(d, dict):
        raise InputError(p, "lens profile must be a JSON object")
    if principal_point not in ("calibrated", "gyroflow"):
        raise InputError(p, f"principal_point must be 'calibrated' or 'gyroflow', got {principal_point!r}")
    dim = d.get("calib_dimension")
    if not isinstance(dim, dict) or "w" not in dim or "h" not in dim:
        raise InputError(p, "lens profile has no 'calib_dimension' {w, h}")
    w, h = _num(p, dim["w"], "calib_dimension.w"), _num(p, dim["h"], "calib_dimension.h")
    if w <= 0 or h <= 0 or w != int(w) or h != int(h):
        raise InputError(p, f"calib_dimension must be positive integers, got {w} x {h}")
    model = _model_name(p, d)
    blk = _params_block(p, d, model)
    K = blk.get("camera_matrix")
    if not isinstance(K, list) or len(K) != 3 or any(not isinstance(r, list) or len(r) != 3 for r in K):
        raise InputError(p, "fisheye_params.camera_matrix must be a 3x3 list")
    fx, fy = _num(p, K[0][0], "camera_matrix[0][0]"), _num(p, K[1][1], "camera_matrix[1][1]")
    cx, cy = _num(p, K[0][2], "camera_matrix[0][2]"), _num(p, K[1][2], "camera_matrix[1][2]")
    if fx <= 0 or fy <= 0:
        raise InputError(p, f"focal lengths must be positive, got fx={fx}, fy={fy}")
    if principal_point == "gyroflow" and not d.get("asymmetrical", False):
        cx, cy = w / 2.0, h / 2.0
    crop = d.get("crop")
    if crop is not None:
        c = _num(p, crop, "crop")
        if c <= 0:
            raise InputError(p, f"crop must be positive, got {c}")
        fx, fy = fx / c, fy / c
    for key in ("input_horizontal_stretch", "input_vertical_stretch"):
        s = d.get(key)
        if s is not None and _num(p, s, key) not in (0.0, 1.0):
            raise InputError(p, f"{key}={s}: anamorphic/stretched profiles are not supported")
    coeffs = blk.get("distortion_coeffs")
    if not isinstance(coeffs, list):
        raise InputError(p, "fisheye_params.distortion_coeffs must be a list")
    dist = [_num(p, v, f"distortion_coeffs[{i}]") for i, v in enumerate(coeffs)]
    try:
        if model == "opencv_fisheye":
            if len(dist) < 4 or any(v != 0.0 for v in dist[4:]):
                raise InputError(p, f"opencv_fisheye needs 4 distortion coefficients (k1..k4), got {len(dist)}")
            camera: CameraModel = FisheyeCamera(int(w), int(h), fx, fy, cx, cy, dist=tuple(dist[:4]))
        else:
            if len(dist) > 5 and any(v != 0.0 for v in dist[5:]):
                raise InputError(p, f"opencv_standard: only k1, k2, p1, p2, k3 are supported, got {len(dist)}")
            camera = PinholeCamera(int(w), int(h), fx, fy, cx, cy, dist=tuple(dist[:5]))
    except ValueError as err:
        raise InputError(p, str(err)) from None
    problem = implausibility(camera)
    if problem is not None:
        raise InputError(p, f"{problem} (calib_dimension {int(w)}x{int(h)})")
    fps = profile_fps(p, d)
    ro_ms = d.get("frame_readout_time")
    readout = 0.0 if ro_ms is None else _num(p, ro_ms, "frame_readout_time") / 1000.0
    problem = readout_problem(readout, fps)
    if problem is not None:
        unrated = "" if fps or readout < 0 else " (the profile gives no fps)"
        raise InputError(p, f"frame_readout_time {ro_ms} ms {problem}{unrated}")
    direction = d.get("frame_readout_direction")
    if direction not in (None, 0, "0", "TopToBottom"):
        raise InputError(p, f"frame_readout_direction {direction!r}: only top-to-bottom readout is supported")
    name = (
        str(d.get("name") or "").strip()
        or " ".join(
            str(d.get(k) or "").strip() for k in ("camera_brand", "camera_model", "lens_model", "camera_setting")
        ).strip()
    )
    return LensProfile(camera=camera, readout=readout, name=name or p.stem, raw=d)


def read_lens_profile(path: str | os.PathLike[str], principal_point: str = "calibrated") -> LensProfile:
    """Read a Gyroflow lens-profile JSON; :class:`InputError` naming the file on any problem."""
    p = Path(path)
    if not p.is_file():
        raise InputError(p, "lens profile not found")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise unreadable(p, err, "lens profile") from None
    if not text.strip():
        raise InputError(p, "lens profile is empty")
    try:
        d = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(p, f"invalid JSON (line {err.lineno}, column {err.colno}: {err.msg})") from None
    except RecursionError:
        raise InputError(p, "invalid lens profile: JSON nested too deeply") from None
    return lens_profile_from_dict(d, p, principal_point=principal_point)

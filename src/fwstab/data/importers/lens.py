"""Which camera a recording uses: ``lens=`` (a Gyroflow lens profile, ``auto`` from the shipped lens
database for the camera the metadata names, ``db:<file>``, a dict of intrinsics, a camera model) resolved at
the video's size (:func:`resolve_lens`)."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel, camera_from_dict

LensSpec = str | os.PathLike | Mapping[str, Any] | CameraModel | None


def _seconds(v: Any, what: str) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise InputError(None, f"{what} must be a number of seconds, got {v!r}") from None
    if not math.isfinite(x) or x < 0:
        raise InputError(None, f"{what} must be >= 0 seconds, got {v!r}")
    return x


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


@dataclass(frozen=True)
class CameraHint:
    """What a file's metadata says about the camera, for ``lens=auto``: brand, model, frame rate."""

    brand: str = ""
    model: str = ""
    fps: float | None = None
    setting: str | None = None  # the lens setting the metadata names (GoPro: Wide, Medium, Linear, ...)


def resolve_lens(
    lens: LensSpec, video_size: tuple[int, int] | None, hint: CameraHint | None = None
) -> tuple[CameraModel | None, float | None, str]:
    """``(camera at the video size, readout from the lens or None, description)``; ``(None, None, "")`` when
    ``lens`` is None. ``lens="auto"``: the best profile of the shipped lens database for the camera ``hint``
    names (:func:`fwstab.io.lens_db.auto_lens`), else a default field of view (the description then starts
    with ``default``: the caller warns); ``lens="db:<file>"``: that database profile."""
    if lens is None:
        return None, None, ""
    if isinstance(lens, str) and (lens == "auto" or lens.startswith("db:")):
        from fwstab.io import lens_db

        if lens.startswith("db:"):
            prof = lens_db.profile_by_file(lens[3:])
            return _fit_camera(prof.camera, video_size, lens), prof.readout, f"{lens} ({prof.name})"
        if video_size is None:
            raise InputError("lens", "lens=auto needs the video (its size picks the profile)")
        w, h = video_size
        prof, why = (None, "the input names no camera")
        if hint is not None and (hint.brand or hint.model):
            prof, why = lens_db.auto_lens(hint.brand, hint.model, w, h, hint.fps, hint.setting)
        if prof is not None:
            return _fit_camera(prof.camera, video_size, "lens=auto"), prof.readout, why
        fov = lens_db.DEFAULT_HFOV_DEG
        return lens_db.default_camera(w, h), None, f"default {fov:g} deg horizontal field of view (lens=auto: {why})"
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


def lens_note(desc: str) -> str | None:
    """What to tell the user about a resolved lens (:func:`resolve_lens`'s description): the default field of
    view is a warning, a database choice is reported; None for a lens the user gave."""
    if desc.startswith("default"):
        return desc
    if desc.startswith("lens database"):
        return f"lens=auto chose {desc}"
    return None

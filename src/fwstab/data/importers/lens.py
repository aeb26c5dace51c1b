"""Which camera a recording uses: ``lens=`` (a Gyroflow lens profile, ``auto`` from the shipped lens
database for the camera the metadata names, ``db:<file>``, a dict of intrinsics, a camera model) resolved at
the video's size (:func:`resolve_lens`)."""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel, camera_from_dict, readout_problem

LensSpec = str | os.PathLike | Mapping[str, Any] | CameraModel | None
log = logging.getLogger(__name__)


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
    """What a file's metadata says about the camera, for ``lens=auto``: brand, model, frame rate, the lens
    setting, whether in-camera stabilization was on, and the file that says so (named in errors)."""

    brand: str = ""
    model: str = ""
    fps: float | None = None
    setting: str | None = None  # the lens setting the metadata names (GoPro: Wide, Medium, Linear, ...)
    eis: str | None = None  # in-camera stabilization: "off", the raw on value (GoPro EISA "Y", "HS Boost"), None
    source: str | None = None  # the file whose metadata this is


def resolve_lens(
    lens: LensSpec, video_size: tuple[int, int] | None, hint: CameraHint | None = None
) -> tuple[CameraModel | None, float | None, str]:
    """``(camera at the video size, readout from the lens or None, description)``; ``(None, None, "")`` when
    ``lens`` is None. ``lens="auto"``: the best profile of the shipped lens database for the camera ``hint``
    names (:func:`fwstab.io.lens_auto.choose_lens`; a match is logged as information), else a fallback, a
    default field of view or a profile of another lens setting (the description then starts with ``no ...``:
    the caller warns, :func:`lens_note`), or an :class:`InputError` where no default makes sense;
    ``lens="db:<file>"``: that database profile."""
    if lens is None:
        return None, None, ""
    if isinstance(lens, str) and (lens == "auto" or lens.startswith("db:")):
        from fwstab.io import lens_auto, lens_db

        if lens.startswith("db:"):
            prof = lens_db.profile_by_file(lens[3:])
            return _fit_camera(prof.camera, video_size, lens), prof.readout, f"{lens} ({prof.name})"
        if video_size is None:
            raise InputError("lens", "lens=auto needs the video (its size picks the profile)")
        w, h = video_size
        hint = hint if hint is not None else CameraHint()
        got = lens_auto.choose_lens(hint.brand, hint.model, w, h, hint.fps, hint.setting, hint.eis, hint.source)
        if not got.warning:
            log.info("%s%s", f"{hint.source}: " if hint.source else "", got.message)
        if got.profile is None:
            return lens_auto.default_camera(w, h), None, got.desc
        return _fit_camera(got.profile.camera, video_size, "lens=auto"), got.readout, got.desc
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
            problem = readout_problem(readout, hint.fps if hint is not None else None)
            if problem is not None:
                raise InputError("lens", f"lens.readout {readout:g} s {problem}")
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
            raise InputError("lens", f"lens={{...}}: {err}") from None
        return _fit_camera(cam, video_size, "lens"), readout, "intrinsics"
    raise InputError("lens", f"lens must be a lens-profile path or a dict of intrinsics, got {type(lens).__name__}")


def lens_note(desc: str) -> str | None:
    """The warning to give about a resolved lens (:func:`resolve_lens`'s description): a fallback of
    ``lens=auto`` (no profile of the camera, or none of its lens setting: the description says ``no ...``);
    None for a database match (logged as information when chosen) and for a lens the user gave."""
    return desc if desc.startswith("no ") else None

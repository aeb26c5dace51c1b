"""``lens=auto``: the lens profile of exactly the camera a file names, ranked by what the file says about its
recording (the database itself, its index and the free-text search are :mod:`fwstab.io.lens_db`).

:func:`choose_lens` (ranked by :func:`rank`) takes the profiles whose brand and model equal the file's (never a
model whose name merely contains the words), at the video's aspect ratio, and prefers what the file says: its
lens setting (GoPro ``VFOV``: Wide, Medium, ...), its in-camera stabilization (an EIS-on calibration is never
used for a file recorded with it off), then a centred principal point, the exact resolution, the closest frame
rate and official profiles; the rest of the order is the file name. A match is reported as information with the
runner-up; a fallback (no profile of the file's setting, or none of the model: a default field of view, or a
refusal for brands of wide-angle cameras) as a warning.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fwstab.errors import InputError
from fwstab.geometry.camera import PinholeCamera
from fwstab.io.lens_db import (
    INDEX,
    Match,
    _model_key,
    _model_keys,
    _norm,
    eis_state,
    file_eis_state,
    load_index,
)
from fwstab.io.lens_profile import LensProfile, lens_profile_from_dict

#: lens settings (GoPro's Wide / Medium / Narrow / Linear / SuperView / HyperView) by the words profiles use
LENS_MODES = {
    "wide": "Wide",
    "medium": "Medium",
    "narrow": "Narrow",
    "linear": "Linear",
    "superview": "SuperView",
    "super": "SuperView",
    "msv": "SuperView",
    "hyperview": "HyperView",
}
LENS_MOD = "Max Lens Mod"  # GoPro's add-on lens (a profile of a HERO with "Max" in its lens or setting)


def lens_modes(text: str, camera_model: str = "") -> frozenset[str]:
    """The lens settings a profile's lens / setting / note names (:data:`LENS_MODES`, :data:`LENS_MOD`)."""
    words = re.findall(r"[a-z]+", str(text or "").lower())
    out = {LENS_MODES[w] for w in words if w in LENS_MODES}
    if _norm(camera_model) != "max" and any(w.startswith("max") for w in words):
        out.add(LENS_MOD)
    return frozenset(out)


def _label(e: dict[str, Any]) -> str:
    return Match(0.0, e).label


#: a principal point further than this share of the image size from its centre marks a doubtful calibration
CENTRE_TOLERANCE = 0.05
#: a brand whose profiles' median horizontal field of view exceeds this (deg) has no sensible default lens
WIDE_BRAND_HFOV_DEG = 100.0


@dataclass(frozen=True)
class Candidate:
    """A profile of the camera's model, with what ranks it (:func:`rank`; smaller ``key`` first)."""

    entry: dict[str, Any]
    key: tuple
    modes: frozenset[str]  # the lens settings it names
    eis: str | None  # what it says about in-camera stabilization
    centre_offset: float  # principal point's distance from the image centre, share of the width / height

    @property
    def label(self) -> str:
        return _label(self.entry)

    @property
    def file(self) -> str:
        return str(self.entry["file"])

    def profile(self) -> LensProfile:
        return lens_profile_from_dict(self.entry, f"lens database: {self.file}")


@dataclass(frozen=True)
class Ranking:
    """The profiles of a camera's model for a video, best first, or why there are none (``reason``)."""

    candidates: list[Candidate]
    reason: str = ""
    mode: str | None = None  # the lens setting the file names, as :data:`LENS_MODES` spells it
    eis: str | None = None  # the file's in-camera stabilization (``"on"`` / ``"off"`` / None)


def _centre_offset(e: dict[str, Any]) -> float:
    dim = e["calib_dimension"]
    blk = e.get("fisheye_params") or e.get("calib_params") or {}
    K = blk.get("camera_matrix") or [[0, 0, 0], [0, 0, 0]]
    w, h = float(dim["w"]), float(dim["h"])
    return max(abs(float(K[0][2]) + 0.5 - w / 2) / w, abs(float(K[1][2]) + 0.5 - h / 2) / h)


def rank(
    brand: str,
    model: str,
    width: int,
    height: int,
    fps: float | None = None,
    setting: str | None = None,
    eis: Any = None,
    index: str | os.PathLike[str] = INDEX,
) -> Ranking:
    """The profiles of exactly this camera (``brand`` and ``model`` equal to the profile's, ignoring case,
    spaces and punctuation: ``MAX`` is not ``HERO9 Black`` with a ``Max Wide`` lens, ``HERO5 Black`` is not
    ``HERO5 Session``) at the video's aspect ratio (1 %), an in-camera-stabilized calibration never for a file
    whose metadata says stabilization was off. Ranked by, in order: the lens setting the file names
    (``setting``: that setting first, then profiles naming none, then others), the file's stabilization state
    (``eis``: the same state first, then an unstated one), a principal point within :data:`CENTRE_TOLERANCE`
    of the centre, the video's very resolution and frame rate, then the closest frame rate (it decides the
    sensor mode: crop, binning), the exact resolution before a scaled one, official profiles, the principal
    point's distance from the centre, then the file name (deterministic)."""
    brand_n, model_k = _norm(brand), _model_key(brand, model)
    file_mode = min(lens_modes(setting or "", model) - {LENS_MOD}, default=None)
    file_eis = file_eis_state(eis)
    name = " ".join(x for x in (brand, model) if x)
    out: list[Candidate] = []
    n_model = n_aspect = 0
    for e, (b, m) in zip(load_index(index)["profiles"], _model_keys(str(index)), strict=True):
        if (brand_n and b != brand_n) or m != model_k:
            continue
        n_model += 1
        dim = e["calib_dimension"]
        w, h = int(dim["w"]), int(dim["h"])
        if abs(w / h - width / height) > 0.01 * width / height:
            continue
        n_aspect += 1
        text = " ".join(str(e.get(k) or "") for k in ("lens_model", "camera_setting", "note"))
        modes = lens_modes(text, model)
        state = eis_state(" ".join((text, str(e.get("name") or ""), Path(str(e["file"])).stem)))
        if file_eis == "off" and state == "on":
            continue
        if file_mode is None:
            mode_tier = 0
        else:
            mode_tier = 0 if modes == {file_mode} else (1 if not modes else 2)
        if file_eis == "on":
            eis_tier = {"on": 0, None: 1, "off": 2}[state]
        else:
            eis_tier = {"off": 0, None: 1, "on": 2}[state]
        off = _centre_offset(e)
        f = float(e.get("fps") or 0.0)
        fps_gap = 0.0 if not fps else (abs(math.log(f / float(fps))) if f > 0 else 1.0)
        exact = (w, h) == (int(width), int(height))
        key = (
            mode_tier,
            eis_tier,
            off > CENTRE_TOLERANCE,
            not (exact and fps_gap < 0.01),  # the very recording mode
            round(fps_gap, 6),  # else the frame rate first: it picks the sensor mode (crop, binning)
            not exact,
            not e.get("official"),
            round(off, 6),
            str(e["file"]),
        )
        out.append(Candidate(e, key, modes, state, off))
    out.sort(key=lambda c: c.key)
    reason = ""
    if not out:
        if not n_model:
            reason = f"no profile for {name} in the lens database"
        elif not n_aspect:
            reason = f"no {name} profile at the aspect ratio of {width}x{height} in the lens database"
        else:
            reason = (
                f"no {name} profile without in-camera stabilization at the aspect ratio of {width}x{height} in the "
                "lens database (the file says it was off; an EIS-on calibration is for a cropped, warped image)"
            )
    return Ranking(out, reason, file_mode, file_eis)


@dataclass(frozen=True)
class AutoLens:
    """``lens=auto``'s choice: the profile (None: a default camera or nothing fits), the readout to use (the
    profile's when it was calibrated at the video's frame rate, else None: unknown), ``desc`` (what
    ``meta.yaml``'s ``camera_source`` records), ``message`` (the line for the user) and whether that line is a
    warning (a fallback: no profile of the model, or none of the file's lens setting) or information."""

    profile: LensProfile | None
    readout: float | None
    desc: str
    message: str
    warning: bool
    runner_up: Candidate | None = None


def brand_hfov_deg(brand: str, index: str | os.PathLike[str] = INDEX) -> float | None:
    """The median horizontal field of view (deg) of the brand's profiles (the equidistant approximation
    ``width / fx`` rad, what a fisheye's edge angle is near); None when the database has none of it."""
    b = _norm(brand)
    v = []
    for e in load_index(index)["profiles"]:
        if b and _norm(e.get("camera_brand")) == b:
            blk = e.get("fisheye_params") or e.get("calib_params") or {}
            fx = float((blk.get("camera_matrix") or [[0]])[0][0] or 0.0)
            if fx > 0:
                v.append(math.degrees(float(e["calib_dimension"]["w"]) / fx))
    return float(sorted(v)[len(v) // 2]) if v else None


def _fallback(brand: str, reason: str, source: Any, index: str | os.PathLike[str]) -> AutoLens:
    """A default camera when one makes sense for the brand, else a refusal naming ``source``."""
    hfov = brand_hfov_deg(brand, index) if brand else None
    if hfov is not None and hfov > WIDE_BRAND_HFOV_DEG:
        raise InputError(
            source,
            f"lens=auto: {reason}; {brand} cameras are wide-angle (median {hfov:.0f} deg horizontal field of view "
            f"in the database), so a default {DEFAULT_HFOV_DEG:g} deg lens would be wrong: pass lens=<Gyroflow lens "
            f"profile .json> or lens=db:<file> (fwstab lens brand={brand} lists them)",
        )
    msg = (
        f"{reason}; using the default {DEFAULT_HFOV_DEG:g} deg horizontal field of view (lens=auto): pass "
        "lens=<Gyroflow lens profile .json> for the real lens"
    )
    return AutoLens(None, None, msg, msg, True)


def choose_lens(
    brand: str,
    model: str,
    width: int,
    height: int,
    fps: float | None = None,
    setting: str | None = None,
    eis: Any = None,
    source: Any = None,
    index: str | os.PathLike[str] = INDEX,
) -> AutoLens:
    """``lens=auto`` for a camera named by a file's metadata (``brand``, ``model``, its lens ``setting`` and
    in-camera stabilization ``eis`` when it says them), for this video's size and rate: the best of
    :func:`rank`. A profile of the model that names the file's setting (or none) is a match, reported as
    information with the runner-up; one of another setting, or one calibrated with stabilization on for a
    file without (or the reverse), or whose principal point is off-centre, is a fallback, a warning. No
    profile of the model (at this aspect ratio): the default camera with a warning, or, for a brand of
    wide-angle cameras (no sensible default), an :class:`InputError` naming ``source`` with the hint to pass
    ``lens=``."""
    name = " ".join(x for x in (brand, model) if x)
    if not _model_key(brand, model):
        why = f"the file's metadata names the brand {brand} but no model" if brand else "the input names no camera"
        return _fallback(brand, f"no lens profile: {why}", source, index)
    r = rank(brand, model, width, height, fps, setting, eis, index)
    if not r.candidates:
        return _fallback(brand, r.reason, source, index)
    best, runner = r.candidates[0], (r.candidates[1] if len(r.candidates) > 1 else None)
    prof = best.profile()
    e = best.entry
    f = float(e.get("fps") or 0.0)
    same_rate = bool(fps) and f > 0 and abs(f / float(fps) - 1.0) < 0.01
    readout = prof.readout if e.get("frame_readout_time") is not None and (same_rate or not fps) else None
    facts = []
    if r.mode is not None:
        facts.append(f"lens setting {r.mode}" if best.modes == {r.mode} else "names no lens setting")
    state = {"on": "EIS on", "off": "EIS off", None: "EIS not stated"}[best.eis]
    facts.append(state if r.eis is None or best.eis is None or best.eis == r.eis else f"{state} (the file: {r.eis})")
    dim = e["calib_dimension"]
    at = f"{dim['w']}x{dim['h']}" + (f" @{f:.5g} fps" if f > 0 else "")
    facts.append(
        f"calibrated at {at}" + ("" if (dim["w"], dim["h"]) == (width, height) else f", scaled to {width}x{height}")
    )
    if e.get("frame_readout_time") is not None and readout is None:
        facts.append("its readout is for another frame rate: not used")
    problems = []
    if r.mode is not None and best.modes and best.modes != {r.mode}:
        problems.append(f"no {r.mode} profile")
    if r.eis is not None and best.eis is not None and best.eis != r.eis:
        problems.append(f"no profile with in-camera stabilization {r.eis}")
    if best.centre_offset > CENTRE_TOLERANCE:
        problems.append("no profile with a centred principal point")
    chosen = f"{best.label} ({best.file})"
    runner_txt = f"; runner-up: {runner.label} ({runner.file})" if runner is not None else "; no other candidate"
    desc = f"lens database: {chosen}"
    if problems:
        what = ", ".join(sorted(m for m in best.modes)) or "unnamed"
        msg = (
            f"{' and '.join(problems)} for {name} in the lens database; using {chosen}, lens setting {what}, "
            f"{'; '.join(facts)}{runner_txt}"
        )
        return AutoLens(prof, readout, msg, msg, True, runner)
    msg = f"lens=auto: {chosen} for the {name}: {', '.join(facts)}{runner_txt}"
    return AutoLens(prof, readout, desc, msg, False, runner)


#: The field of view ``lens=auto`` assumes for a camera the database does not know (a typical phone's main
#: camera in 16:9 video; action and FPV cameras are wider: give their profile).
DEFAULT_HFOV_DEG = 75.0


def default_camera(width: int, height: int) -> PinholeCamera:
    """An undistorted pinhole camera of :data:`DEFAULT_HFOV_DEG` horizontal field of view, centred."""
    fx = 0.5 * width / math.tan(math.radians(DEFAULT_HFOV_DEG) / 2.0)
    return PinholeCamera(int(width), int(height), fx, fx, (width - 1) / 2.0, (height - 1) / 2.0)

"""Gyroflow's lens-profile database, shipped as one compressed index, and a lookup by camera and setting.

The database (gyroflow/lens_profiles, CC0 1.0; ``../shared/data/lens-profiles/``) is 9,810 JSON profiles.
:func:`build_index` reduces each supported, plausible one (the distortion models :mod:`fwstab.io.lens_profile`
reads, intrinsics a lens can have) to the keys that parser uses and writes them all into :data:`INDEX`
(``lens_profiles.json.xz``, beside this module, ~0.4 MB), with the source commit and licence.

``lens=auto`` (:func:`choose_lens`, ranked by :func:`rank`) takes the profiles of exactly the camera a file's
metadata names (brand and model equal, never a model whose name merely contains the words), at the video's
aspect ratio, and prefers what the file says about its recording: its lens setting (GoPro ``VFOV``: Wide,
Medium, ...), its in-camera stabilization (an EIS-on calibration is never used for a file recorded with it
off), then a centred principal point, the exact resolution, the closest frame rate and official profiles; the
rest of the order is the file name. A match is reported as information with the runner-up; a fallback (no
profile of the file's setting, or none of the model: a default field of view, or a refusal for brands of
wide-angle cameras) as a warning.

:func:`search` is the free-text lookup of ``python -m fwstab.lens search=...``:

- **text**: every word of ``query`` (and of ``brand`` / ``model`` / ``lens`` / ``setting`` when given) must
  appear in the profile's brand, model, lens, setting, note or file name (case-insensitive; ``hero 5`` also
  matches ``HERO5``); more matched fields rank higher;
- **size**: with ``width`` x ``height``, only profiles of the same aspect ratio (1 %) qualify, and an exact
  resolution ranks above a scaled one (intrinsics scale with the image);
- **fps**: closer frame rates rank higher (a setting's readout and crop can differ by fps);
- ties: profiles whose note does not say stabilization (EIS, HyperSmooth, RockSteady) was on, official ones
  (``official: true``), then the file name.
"""

from __future__ import annotations

import functools
import itertools
import json
import lzma
import math
import os
import re
import tarfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fwstab.errors import InputError
from fwstab.geometry.camera import PinholeCamera, readout_problem
from fwstab.io.lens_profile import LensProfile, lens_profile_from_dict

INDEX = Path(__file__).with_name("lens_profiles.json.xz")
KEEP = (
    "name",
    "camera_brand",
    "camera_model",
    "lens_model",
    "camera_setting",
    "note",
    "calib_dimension",
    "fps",
    "distortion_model",
    "use_opencv_fisheye",
    "use_opencv_standard",
    "crop",
    "asymmetrical",
    "frame_readout_time",
    "frame_readout_direction",
    "input_horizontal_stretch",
    "input_vertical_stretch",
    "official",
)
_PARAMS = ("camera_matrix", "distortion_coeffs")


def _reduce(d: dict[str, Any]) -> dict[str, Any]:
    out = {k: d[k] for k in KEEP if k in d and d[k] not in (None, "")}
    for blk in ("fisheye_params", "calib_params"):
        if isinstance(d.get(blk), dict):
            out[blk] = {k: d[blk][k] for k in _PARAMS if k in d[blk]}
    return out


def _rounded(v: Any) -> Any:
    """Floats to 8 significant digits (calibrations carry 16; a pixel's millionth is far below their error)."""
    if isinstance(v, float):
        return float(f"{v:.8g}")
    if isinstance(v, list):
        return [_rounded(x) for x in v]
    if isinstance(v, dict):
        return {k: _rounded(x) for k, x in v.items()}
    return v


def _readout_is_impossible(d: dict[str, Any]) -> bool:
    """Whether a profile's ``frame_readout_time`` is a number no camera reads out in (longer than a frame at
    its ``fps``), a slip the index drops rather than the profile's calibration."""
    try:
        ro, fps = float(d["frame_readout_time"]) / 1000.0, float(d.get("fps") or 0.0)
    except (KeyError, TypeError, ValueError):
        return False
    return ro >= 0 and readout_problem(ro, fps or None) is not None


def build_index(tar_path: str | os.PathLike[str], out: str | os.PathLike[str] = INDEX, source: str = "") -> dict:
    """Read every profile of Gyroflow's database tarball ``tar_path``; write the supported, plausible ones
    (:func:`fwstab.io.lens_profile.lens_profile_from_dict`) to ``out``; an impossible readout (longer than a
    frame) is dropped from a profile that is otherwise kept. Returns counts (read, kept, skipped by reason,
    readouts dropped)."""
    from fwstab.io.atomic import atomic_file

    path = Path(tar_path)
    if not path.is_file():
        raise InputError(path, "lens database tarball not found")
    rows, skipped, n, dropped = [], {}, 0, 0
    try:
        with tarfile.open(path, "r:*") as tar:
            for m in tar:
                if not (m.isfile() and m.name.lower().endswith(".json")):
                    continue
                n += 1
                f = tar.extractfile(m)
                try:
                    d = json.loads(f.read().decode("utf-8-sig")) if f is not None else None
                except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
                    skipped["unparsable"] = skipped.get("unparsable", 0) + 1
                    continue
                if not isinstance(d, dict):
                    skipped["not an object"] = skipped.get("not an object", 0) + 1
                    continue
                r = _reduce(d)
                if _readout_is_impossible(r):
                    del r["frame_readout_time"]
                    dropped += 1
                try:
                    lens_profile_from_dict(r, m.name)
                except InputError as err:
                    key = re.sub(r"[-+]?\d[\d.e+-]*", "#", err.problem.split(":")[0])[:60]
                    skipped[key] = skipped.get(key, 0) + 1
                    continue
                r["file"] = m.name.removeprefix("./")
                rows.append(_rounded(r))
    except tarfile.ReadError:
        raise InputError(path, "not a tar archive of lens profiles (plain, gzip, bz2 or xz)") from None
    except (tarfile.TarError, lzma.LZMAError, EOFError, zlib.error, OSError) as err:
        raise InputError(path, f"damaged tar archive of lens profiles ({type(err).__name__}: {err})") from None
    if not rows:
        raise InputError(path, f"no usable lens profile in it ({n} JSON files read): the index is left as it was")
    rows.sort(key=lambda r: r["file"])
    doc = {"source": source, "licence": "CC0-1.0", "profiles": rows}
    with atomic_file(out) as tmp:
        tmp.write_bytes(lzma.compress(json.dumps(doc, separators=(",", ":")).encode(), preset=9 | lzma.PRESET_EXTREME))
    load_index.cache_clear()
    _tokens.cache_clear()
    _model_keys.cache_clear()
    return {"read": n, "kept": len(rows), "skipped": skipped, "readout_dropped": dropped}


@functools.lru_cache(maxsize=2)
def load_index(path: str | os.PathLike[str] = INDEX) -> dict[str, Any]:
    """The index document ``{"source", "licence", "profiles": [...]}`` (cached)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(p, "lens database index not found (python -m fwstab.lens build=<gyroflow tarball>)")
    try:
        return json.loads(lzma.decompress(p.read_bytes()))
    except (lzma.LZMAError, json.JSONDecodeError, UnicodeDecodeError) as err:
        raise InputError(p, f"corrupt lens database index ({err.__class__.__name__})") from None


@dataclass(frozen=True)
class Match:
    score: float
    entry: dict[str, Any]

    @property
    def label(self) -> str:
        e = self.entry
        dim = e.get("calib_dimension", {})
        parts = [e.get(k) for k in ("camera_brand", "camera_model", "lens_model", "camera_setting")]
        text = " ".join(str(p) for p in parts if p)
        fps = e.get("fps")
        return f"{text} {dim.get('w')}x{dim.get('h')}" + (f" @{float(fps):.5g}fps" if fps else "")

    def profile(self) -> LensProfile:
        return lens_profile_from_dict(self.entry, f"lens database: {self.entry['file']}")


def _norm(s: Any) -> str:
    return re.sub(r"[^a-z0-9]+", "", str(s or "").lower())


def _words(s: str | None) -> list[str]:
    return [w for w in (_norm(x) for x in re.split(r"[^A-Za-z0-9]+", s or "")) if w]


def _glue_numbers(words: list[str]) -> list[str]:
    """``hero 5`` -> ``hero5``: a bare number belongs to the word before it (a model number)."""
    out: list[str] = []
    for w in words:
        if out and w.isdigit() and out[-1].isalpha():
            out[-1] += w
        else:
            out.append(w)
    return out


_FIELDS = ("camera_brand", "camera_model", "lens_model", "camera_setting", "note", "file")


@functools.lru_cache(maxsize=2)
def _tokens(index: str) -> list[tuple[frozenset[str], ...]]:
    """Per profile, per field: its words and each adjacent pair glued (``HERO 5`` -> hero, 5, hero5)."""
    out = []
    for e in load_index(index)["profiles"]:
        per = []
        for k in _FIELDS:
            w = _words(Path(str(e.get(k) or "")).stem if k == "file" else str(e.get(k) or ""))
            per.append(frozenset(w) | {a + b for a, b in itertools.pairwise(w)})
        out.append(tuple(per))
    return out


def _hits(word: str, fields: tuple[frozenset[str], ...]) -> int:
    """In how many fields ``word`` is a word (or, 4+ characters long, the start of one)."""
    n = 0
    for f in fields:
        if word in f or (len(word) >= 4 and any(t.startswith(word) for t in f)):
            n += 1
    return n


def search(
    query: str | None = None,
    *,
    brand: str | None = None,
    model: str | None = None,
    lens: str | None = None,
    setting: str | None = None,
    width: int | None = None,
    height: int | None = None,
    fps: float | None = None,
    limit: int = 10,
    index: str | os.PathLike[str] = INDEX,
) -> list[Match]:
    """Profiles matching the query, best first (ranking in the module docstring); ``brand`` must be the
    profile's brand."""
    words = _glue_numbers(_words(query) + _words(model) + _words(lens) + _words(setting))
    brand_n = _norm(brand) if brand else None
    out = []
    profiles = load_index(index)["profiles"]
    for e, fields in zip(profiles, _tokens(str(index)), strict=True):
        if brand_n is not None and _norm(e.get("camera_brand")) != brand_n:
            continue
        hits = [_hits(w, fields) for w in words]
        if not all(hits):
            continue
        score = float(sum(hits))
        dim = e["calib_dimension"]
        w, h = float(dim["w"]), float(dim["h"])
        if width and height:
            if abs(w / h - width / height) > 0.01 * width / height:
                continue
            score += 3.0 if (int(w), int(h)) == (int(width), int(height)) else 1.0 / (1.0 + abs(math.log(w / width)))
        if fps:
            f = float(e.get("fps") or 0.0)
            score += 1.0 / (1.0 + abs(f - float(fps))) if f > 0 else 0.0
        if not says_stabilized(" ".join(str(e.get(k) or "") for k in ("note", "camera_setting", "file"))):
            score += 0.5
        if e.get("official"):
            score += 0.25
        out.append(Match(score, e))
    out.sort(key=lambda m: (-m.score, m.entry["file"]))
    return out[: max(0, int(limit))] if limit else out


# ------------------------------------------------------------------------------------------------ lens=auto
_SEP = re.compile(r"[-_:=/,;()\[\]]+|\s+")
_EIS_OFF = re.compile(
    r"\bno ?eis\b|\beis ?(?:off|no|n|0)\b|\boff ?eis\b|\bnon ?eis\b"
    r"|\b(?:stab\w*|hs|hypersmooth|rocksteady|flowstate|ois) ?(?:off|no|n|0)\b"
    r"|\b(?:without|no|off) (?:stab\w*|hypersmooth|rocksteady|flowstate)\b"
)
_EIS_ON = re.compile(r"\beis\b|\bhs\b|hypersmooth|rocksteady|flowstate|\bstab\w*|\bboost\b")


def eis_state(text: str) -> str | None:
    """What a profile's note / setting / name says about in-camera stabilization: ``"off"`` (``NO-EIS``,
    ``OFF EIS``, ``EIS-N``, ``stab off``), ``"on"`` (``EIS-Y``, ``HS EIS``, ``HS Boost``, ``HyperSmooth``,
    ``RockSteady``, ``Stab ON``), None when it says neither."""
    t = " " + _SEP.sub(" ", str(text or "").lower()) + " "
    if _EIS_OFF.search(t):
        return "off"
    return "on" if _EIS_ON.search(t) else None


def says_stabilized(text: str) -> bool:
    """Whether a profile's note / setting / name says in-camera stabilization was on (:func:`eis_state`)."""
    return eis_state(text) == "on"


def file_eis_state(value: Any) -> str | None:
    """A file's metadata on in-camera stabilization (``in_camera_stabilization``: ``"off"``, GoPro's raw
    ``EISA`` such as ``Y`` / ``HS Boost``) as ``"off"`` / ``"on"``; None when it says nothing."""
    if value is None or not str(value).strip():
        return None
    v = str(value).strip().lower()
    return "off" if v in ("off", "n", "no", "n/a", "false", "0") else "on"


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


def _model_key(brand: str | None, model: str | None) -> str:
    """The model's name without the brand's words, normalized (``GoPro HERO5 Black`` -> ``hero5black``)."""
    brand_words = set(_words(brand))
    return "".join(w for w in _words(model) if w not in brand_words)


@functools.lru_cache(maxsize=2)
def _model_keys(index: str) -> list[tuple[str, str]]:
    """Per profile: its brand normalized and its :func:`_model_key` (cached per index)."""
    return [
        (_norm(e.get("camera_brand")), _model_key(e.get("camera_brand"), e.get("camera_model")))
        for e in load_index(index)["profiles"]
    ]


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
            f"profile .json> or lens=db:<file> (python -m fwstab.lens brand={brand} lists them)",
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


def profile_by_file(name: str) -> LensProfile:
    """The database profile whose ``file`` is ``name`` (as ``python -m fwstab.lens`` lists it)."""
    for e in load_index()["profiles"]:
        if e["file"] == name:
            return lens_profile_from_dict(e, f"lens database: {name}")
    raise InputError(None, f"lens=db:{name}: no such profile in the lens database (python -m fwstab.lens search=...)")

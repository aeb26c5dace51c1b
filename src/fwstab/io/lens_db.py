"""Gyroflow's lens-profile database, shipped as one compressed index, and a lookup by camera and setting.

The database (gyroflow/lens_profiles, CC0 1.0; ``../shared/data/lens-profiles/``) is 9,810 JSON profiles.
:func:`build_index` reduces each supported, plausible one (the distortion models :mod:`fwstab.io.lens_profile`
reads, intrinsics a lens can have) to the keys that parser uses and writes them all into :data:`INDEX`
(``lens_profiles.json.xz``, beside this module, ~0.4 MB), with the source commit and licence.

``lens=auto`` (the camera a file names, ranked by what the file says) is :mod:`fwstab.io.lens_auto`.

:func:`search` is the free-text lookup of ``fwstab lens search=...``:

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
from fwstab.geometry.camera import readout_problem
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
        raise InputError(p, "lens database index not found (fwstab lens build=<gyroflow tarball>)")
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


def profile_by_file(name: str) -> LensProfile:
    """The database profile whose ``file`` is ``name`` (as ``fwstab lens`` lists it)."""
    for e in load_index()["profiles"]:
        if e["file"] == name:
            return lens_profile_from_dict(e, f"lens database: {name}")
    raise InputError(None, f"lens=db:{name}: no such profile in the lens database (fwstab lens search=...)")

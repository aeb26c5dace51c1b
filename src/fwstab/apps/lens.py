"""``fwstab lens search="gopro hero5" [width=1920 height=1080 fps=59.94]``: the lens-profile
candidates in the shipped Gyroflow database (:mod:`fwstab.io.lens_db`) for free text, best first.

``brand=GoPro camera="HERO5 Black" width=854 height=480 [fps= setting=Medium eis=off]`` lists the profiles of
exactly that camera as ``lens=auto`` ranks them (:func:`fwstab.io.lens_auto.rank`), and ``input=<camera file>``
does so for what the file's own metadata says (brand, model, lens setting, in-camera stabilization, size and
rate), then prints the choice ``lens=auto`` makes. ``build=<gyroflow-lens-profiles.tar.xz>`` rebuilds the
index. Any listed file can be passed as ``lens=db:<file>`` to ``fwstab stabilize`` / ``fwstab import``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.errors import InputError
from fwstab.io.lens_auto import choose_lens, rank
from fwstab.io.lens_db import INDEX, build_index, load_index, search


def _size(v: Any, key: str) -> int | None:
    if v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise InputError(None, f"{key} must be a positive number of pixels, got {v!r}") from None
    if not (math.isfinite(x) and x == int(x) and 0 < x <= 32768):
        raise InputError(None, f"{key} must be a positive whole number of pixels (at most 32768), got {v!r}")
    return int(x)


def _fps(v: Any) -> float | None:
    if v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise InputError(None, f"fps must be a positive number, got {v!r}") from None
    if not (math.isfinite(x) and 0 < x <= 10000):
        raise InputError(None, f"fps must be a positive number of frames per second, got {v!r}")
    return x


def _limit(v: Any) -> int:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise InputError(None, f"limit must be a whole number >= 0 (0 = all), got {v!r}") from None
    if not (math.isfinite(x) and x == int(x) and x >= 0):
        raise InputError(None, f"limit must be a whole number >= 0 (0 = all), got {v!r}")
    return int(x)


def _from_file(path: str) -> dict[str, Any]:
    """What a camera file's metadata says, as the keys of this app (telemetry-parser and the container)."""
    from fwstab.io.telemetry import read_telemetry
    from fwstab.io.video import probe_video

    p = Path(path)
    info = probe_video(p)
    log = read_telemetry(p)
    return {
        "brand": log.camera,
        "model": log.model,
        "setting": log.metadata.get("lens_setting"),
        "eis": log.metadata.get("in_camera_stabilization"),
        "width": info.width,
        "height": info.height,
        "fps": float(info.fps) or None,
    }


def lens(cfg: DictConfig) -> list[Any]:
    if cfg.build:
        stats = build_index(str(cfg.build), INDEX, source=str(cfg.source or cfg.build))
        print(
            f"wrote {INDEX}: {stats['kept']} of {stats['read']} profiles (skipped: {stats['skipped']}; impossible "
            f"readouts dropped: {stats['readout_dropped']})"
        )
        return []
    q = {
        "brand": cfg.brand,
        "model": cfg.camera,
        "setting": cfg.setting,
        "eis": cfg.eis,
        "width": _size(cfg.width, "width"),
        "height": _size(cfg.height, "height"),
        "fps": _fps(cfg.fps),
    }
    limit = _limit(cfg.limit)
    if (q["width"] is None) != (q["height"] is None):
        raise InputError(None, "give both width= and height= (the video's size), or neither")
    if cfg.input:
        q.update({k: v for k, v in _from_file(str(cfg.input)).items() if v is not None and q.get(k) is None})
    doc = load_index()
    src = doc.get("source") or INDEX.name
    if q["model"]:
        if q["width"] is None:
            raise InputError(None, "brand= camera= ranks for a video: give width= and height= (or input=<file>)")
        r = rank(str(q["brand"] or ""), str(q["model"]), q["width"], q["height"], q["fps"], q["setting"], q["eis"])
        found = r.candidates[:limit] if limit else r.candidates
        said = ", ".join(f"{k} {q[k]:g}" if k == "fps" else f"{k} {q[k]}" for k in ("setting", "eis", "fps") if q[k])
        print(
            f"{len(r.candidates)} profile(s) of {q['brand'] or ''} {q['model']} at {q['width']}x{q['height']}"
            + (f" ({said})" if said else "")
            + f" in {len(doc['profiles'])} ({src}), as lens=auto ranks them:"
            + (f" {r.reason}" if r.reason else "")
        )
        for c in found:
            modes = ", ".join(sorted(c.modes)) or "-"
            print(
                f"  {c.label}  [setting {modes}; EIS {c.eis or '?'}; centre off {c.centre_offset:.1%}]"
                f"\n         lens=db:{c.file}"
            )
        if cfg.input:
            try:
                got = choose_lens(
                    str(q["brand"] or ""),
                    str(q["model"]),
                    q["width"],
                    q["height"],
                    q["fps"],
                    q["setting"],
                    q["eis"],
                    cfg.input,
                )
            except InputError as err:
                print(f"lens=auto refuses: {err.problem}")
            else:
                print(("lens=auto warns: " if got.warning else "") + got.message)
        _show(cfg, [c.profile() for c in found[:1]])
        return found
    if not (cfg.search or cfg.brand):
        raise InputError(
            None,
            'search="<words>", brand= [camera= width= height=] or input=<camera file> is required, e.g. '
            'search="gopro hero5 black"',
        )
    found = search(
        str(cfg.search or ""), brand=q["brand"], width=q["width"], height=q["height"], fps=q["fps"], limit=limit
    )
    print(f"{len(found)} match(es) in {len(doc['profiles'])} profiles ({src}):")
    for m in found:
        print(f"  {m.score:5.2f}  {m.label}\n         lens=db:{m.entry['file']}")
    _show(cfg, [m.profile() for m in found[:1]])
    return found


def _show(cfg: DictConfig, profiles: list) -> None:
    if cfg.show and profiles:
        p = profiles[0]
        c = p.camera
        print(
            f"best: {type(c).__name__} {c.width}x{c.height} fx={c.fx:.2f} fy={c.fy:.2f} cx={c.cx:.2f} "
            f"cy={c.cy:.2f} dist={list(c.dist)} readout={p.readout * 1e3:.2f} ms"
        )


main = hydra_app("lens")(lens)

if __name__ == "__main__":
    main()

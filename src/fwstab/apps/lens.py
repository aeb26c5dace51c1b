"""``fwstab lens search="gopro hero5" [width=1920 height=1080 fps=59.94]``: the lens-profile
candidates in the shipped Gyroflow database (:mod:`fwstab.io.lens_db`), best first, as ``lens=auto`` ranks
them; ``build=<gyroflow-lens-profiles.tar.xz>`` rebuilds the index. Any listed file can be passed as
``lens=db:<file>`` to ``fwstab.stabilize`` / ``fwstab.data.import``."""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.errors import InputError
from fwstab.io.lens_db import INDEX, build_index, load_index, search


def lens(cfg: DictConfig) -> list[Any]:
    if cfg.build:
        stats = build_index(str(cfg.build), INDEX, source=str(cfg.source or cfg.build))
        print(f"wrote {INDEX}: {stats['kept']} of {stats['read']} profiles (skipped: {stats['skipped']})")
        return []
    if not (cfg.search or cfg.brand):
        raise InputError(None, 'search="<words>" (or brand=) is required, e.g. search="gopro hero5 black"')
    size = (int(cfg.width), int(cfg.height)) if cfg.width and cfg.height else (None, None)
    found = search(
        str(cfg.search or ""),
        brand=cfg.brand,
        width=size[0],
        height=size[1],
        fps=float(cfg.fps) if cfg.fps else None,
        limit=int(cfg.limit),
    )
    doc = load_index()
    print(f"{len(found)} match(es) in {len(doc['profiles'])} profiles ({doc.get('source') or INDEX.name}):")
    for m in found:
        print(f"  {m.score:5.2f}  {m.label}\n         lens=db:{m.entry['file']}")
    if cfg.show and found:
        p = found[0].profile()
        c = p.camera
        print(
            f"best: {type(c).__name__} {c.width}x{c.height} fx={c.fx:.2f} fy={c.fy:.2f} cx={c.cx:.2f} "
            f"cy={c.cy:.2f} dist={list(c.dist)} readout={p.readout * 1e3:.2f} ms"
        )
    return found


main = hydra_app("lens")(lens)

if __name__ == "__main__":
    main()

"""``fwstab benchmark paths``: the ground truth of planned camera paths, per clip and mean; no video is rendered.

Examples::

    fwstab benchmark paths data=data/synth-v20 'methods=[none,gyroflow_default,plain3d:0.1,lowpass:1.0]'
    fwstab benchmark paths data=data/synth-v5 'checkpoints={full: src/fwstab/weights/full.ckpt}' sync=truth
    fwstab benchmark paths data=data/synth-bench split=test method=optimal horizon_lock=1 warp.zoom.max_zoom=1.1
    fwstab benchmark paths 'clips=[data/faults/clips/a,data/faults/clips/b]' method=gyroflow_default

The rows: each path spec of ``methods`` (a ``conf/method`` name, ``plain3d:<τ>``, ``lowpass:<Hz>[:<order>]``,
``causal:<τ>:<lookahead>``, ``lowpass-pinned:<Hz>`` ..., :func:`fwstab.benchmark.pathlevel.spec_method`), each
checkpoint of ``checkpoints`` (``method=model`` with it and ``checkpoint_overrides``) and the one ``method=``
with its ``method.*`` options (named ``label``, else its option name). Every row is planned as ``fwstab
stabilize`` plans it, with this run's ``horizon_lock`` / ``pitch_lock``, ``warp.zoom.*`` (zoom limit, re-plans)
and ``warp.rows``: the clips, the sync (``sync=prepared|truth``) and the scores are
:mod:`fwstab.benchmark.pathlevel`'s. With ``sync=truth`` a checkpoint's network still reads the inputs of its own
preparation (synced by its estimate); the plan applies its correction to the real path at the true offset. On a
clip whose IMU clock drifts or steps, ``sync=truth`` maps the log onto the true clock, and a preparation cached from
the raw log (``fwstab prepare``) applies its constant offset to the mapped one: its network inputs are then off by
that offset (``fwstab benchmark robustness`` prepares every clip afresh from the synced log instead). A row
that fails on a clip (bad input: one error line) is reported as failed there and the others go on; its mean is
over the clips it ran on.

Output: a rich table of the means (and one of the per-clip attenuation), and the JSON ``{"clips", "skipped",
"sync", "paths": {row: {"mean": {...}, "clips": [{"clip", "category", scores...} | {"clip", "error"}]}}}``
(``out=``, else ``benchmark_paths.json`` in the run's folder); the function returns the same dict.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.benchmark.pathlevel import (
    Planned,
    PostLevelled,
    calm_clips,
    checkpoint_method,
    clip_source,
    mean_of,
    path_options,
    plan_clip,
    plan_scores,
    print_table,
    quiet,
    select_clips,
    spec_method,
    write_results,
)
from fwstab.data.clip import Clip
from fwstab.errors import FwstabError, InputError
from fwstab.methods import Method, build_method

#: a row's scores on one planned clip
Scorer = Callable[[Clip, Planned], dict[str, Any]]

log = logging.getLogger(__name__)

#: the rows when none is asked for
DEFAULT_METHODS = ("none", "gyroflow_default", "plain3d", "lowpass")
#: the columns of the means table: (header, score key)
COLUMNS = (
    ("atten dB", "attenuation_db"),
    ("jitter deg/s", "jitter_deg_s"),
    ("dev deg", "deviation_deg"),
    ("crop", "crop"),
    ("zoom max", "zoom_max"),
    ("need max", "need_max"),
    ("over (all clips)", "over"),
    ("horizon deg", "horizon_deg"),
)


def _method_label(cfg: DictConfig, method: Method) -> str:
    if cfg.get("label"):
        return str(cfg.label)
    from hydra.core.hydra_config import HydraConfig

    if HydraConfig.initialized():
        choice = HydraConfig.get().runtime.choices.get("method")
        if choice:
            return str(choice)
    return method.name


def path_methods(cfg: DictConfig) -> list[tuple[str, Method]]:
    """``(row name, method)`` of every row ``cfg`` asks for (module docstring)."""
    rows: list[tuple[str, Method]] = []
    given = cfg.get("method") is not None or bool(cfg.checkpoints)
    specs = cfg.methods if cfg.methods is not None else ([] if given else list(DEFAULT_METHODS))
    if isinstance(specs, str):
        specs = [specs]
    rows += [(str(s), spec_method(str(s))) for s in specs]
    extra = list(cfg.get("checkpoint_overrides") or [])
    rows += [(str(n), checkpoint_method(str(n), ckpt, extra)) for n, ckpt in (cfg.checkpoints or {}).items()]
    if cfg.get("method") is not None:
        m = build_method(cfg.method)
        if not isinstance(m, Method):
            raise InputError(None, f"method: {m.name} renders its own video and has no camera path to score")
        rows.append((_method_label(cfg, m), m))
    if not rows:
        raise InputError(None, "nothing to score: give methods=[...], checkpoints={...} or method=<name>")
    names = [n for n, _ in rows]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(None, f"rows named twice: {', '.join(dup)} (label= names the method= row)")
    if cfg.horizon_post:
        rows = [(n, PostLevelled(m) if m.levels_itself else m) for n, m in rows]
    return rows


def score_rows(cfg: DictConfig, score: Scorer = plan_scores) -> dict[str, Any]:
    """Every row of ``cfg`` (:func:`path_methods`) planned on every clip and scored by ``score(clip, planned)``
    (a row failing on a clip with bad input is recorded with its error); the results of the module docstring."""
    opts = path_options(cfg)
    rows = path_methods(cfg)
    clips, skipped = calm_clips(select_clips(cfg), cfg.max_input_jitter)
    if skipped:
        log.info(f"max_input_jitter={cfg.max_input_jitter:g}: {len(skipped)} clips left out, {len(clips)} scored")
    per: dict[str, list[dict[str, Any]]] = {name: [] for name, _ in rows}
    t0 = time.perf_counter()
    with quiet("fwstab.stabilize", "fwstab.methods"):
        for clip in clips:
            head = {"clip": clip.id, "category": clip.meta.category}
            try:
                src = clip_source(clip, str(cfg.sync))
            except FwstabError as err:
                for name, _ in rows:
                    per[name].append({**head, "error": str(err)})
                log.warning(f"{clip.id}: {err}")
                continue
            cells, memo = [], {}
            for name, method in rows:
                try:
                    scores = score(clip, plan_clip(src, method, opts, memo=memo))
                    per[name].append({**head, **scores})
                    cells.append(f"{name} {scores['attenuation_db']:.2f} dB")
                except FwstabError as err:
                    per[name].append({**head, "error": str(err)})
                    cells.append(f"{name} failed")
                    log.warning(f"{clip.id}, {name}: {err}")
            log.info(f"{clip.id}: " + ", ".join(cells))
    return {
        "sync": str(cfg.sync),
        "clips": [c.id for c in clips],
        "skipped": skipped,
        "seconds": time.perf_counter() - t0,
        "paths": {name: {"mean": mean_of(rs), "clips": rs} for name, rs in per.items()},
    }


def benchmark_paths(cfg: DictConfig) -> dict[str, Any]:
    """Score every row on every clip (module docstring); returns the results written as JSON."""
    result = score_rows(cfg)
    _print(result)
    write_results(cfg, "benchmark_paths", result)
    return result


def row_count(p: dict[str, Any]) -> str:
    """``"<clips ok>"``, with ``" (<n> failed)"`` when the row failed on some."""
    ok = sum("error" not in r for r in p["clips"])
    failed = len(p["clips"]) - ok
    return f"{ok}" + (f" ({failed} failed)" if failed else "")


def _print(result: dict[str, Any]) -> None:
    paths = result["paths"]
    header = ["path", "clips", *(h for h, _ in COLUMNS)]
    body = []
    for name, p in paths.items():
        count = row_count(p)
        cells = [p["mean"].get(k) for _, k in COLUMNS]
        cells[[k for _, k in COLUMNS].index("over")] = sum(r.get("over", 0) for r in p["clips"])
        body.append([name, count, *cells])
    n = len(result["clips"])
    print_table(f"path-level ground truth, mean of {n} clips (sync={result['sync']})", header, body)
    if n > 1:
        at = {(name, r["clip"]): r.get("attenuation_db") for name, p in paths.items() for r in p["clips"]}
        per = [[cid, *(at.get((name, cid)) for name in paths)] for cid in result["clips"]]
        print_table("attenuation dB per clip", ["clip", *paths], per)


main = hydra_app("benchmark_paths")(benchmark_paths)

if __name__ == "__main__":
    main()

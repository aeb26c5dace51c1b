"""``fwstab prepare data=<dataset>``: flow, foreground masks, cleaned flow, small frames and the
gyro–video offset for every clip, cached under ``<root>/cache/prepare-<key>/`` (see
:mod:`fwstab.motion.prepare`). A second run is a no-op; a changed parameter recomputes into a new key.

A clip that fails (corrupt frame, IMU that does not cover the video, ...) is reported with its error and
leaves nothing cached; the other clips still finish, and the run exits with status 2 at the end.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml
from hydra.utils import instantiate
from joblib import Parallel, delayed
from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import hydra_app
from fwstab.config import to_dataclass
from fwstab.data import Dataset
from fwstab.data.cache import dataset_file, prepared_clip_dir, prepared_dir
from fwstab.errors import FwstabError, InputError
from fwstab.io.atomic import write_text_atomic
from fwstab.motion.prepare import PrepareConfig, cache_key, is_prepared, prepare_clip
from fwstab.utils.progress import progress_bar


def select_clips(ds: Dataset, splits: list[str] | None, clips: list[str] | None) -> list[str]:
    ids = [i for s in splits for i in ds.ids(s)] if splits else ds.ids()
    if clips:
        unknown = sorted(set(clips) - set(ds.ids()))
        if unknown:
            raise InputError(dataset_file(ds.root), f"unknown clip id(s) {unknown}")
        ids = [i for i in ids if i in set(clips)]
    return ids


def _prepare_one(root: Path, clip_id: str, out: Path, flow_cfg: Any, fg_cfg: Any, pcfg: PrepareConfig) -> dict:
    """One clip in a worker process; returns a summary row (errors are caught and reported)."""
    try:
        ds = Dataset.load(root)
        res = prepare_clip(ds.clip(clip_id), out, instantiate(flow_cfg), instantiate(fg_cfg), pcfg)
        return _row(res)
    except FwstabError as err:
        return {"clip": clip_id, "status": "failed", "error": str(err)}


def _row(res) -> dict:
    row = {"clip": res.clip_id, "status": "prepared", "seconds": round(res.seconds, 2), "sync": res.sync_note}
    if res.sync is not None:
        row.update(offset_ms=round(res.sync.offset * 1e3, 3), confidence=round(res.sync.confidence, 3))
    return row


def prepare(cfg: DictConfig) -> Path:
    """Prepare the dataset ``cfg.data``; returns the cache folder."""
    ds = Dataset.load(cfg.data)
    pcfg = to_dataclass(PrepareConfig, cfg.motion.prepare, "motion.prepare")
    flow = instantiate(cfg.motion.flow)
    fg = instantiate(cfg.motion.foreground)
    key, desc = cache_key(flow, fg, pcfg)
    cache = prepared_dir(ds.root, key)
    splits = list(cfg.splits) if cfg.splits else None
    ids = select_clips(ds, splits, list(cfg.clips) if cfg.clips else None)
    shard, nsh = int(cfg.shard), int(cfg.num_shards)
    if not 0 <= shard < nsh:
        raise InputError(None, f"shard must be in [0, num_shards={nsh}), got {shard}")
    cache.mkdir(parents=True, exist_ok=True)
    if not (cache / "key.yaml").exists():
        write_text_atomic(cache / "key.yaml", yaml.safe_dump(desc, sort_keys=False))
    ids = ids[shard::nsh]
    rows, todo = [], []
    for cid in ids:
        if not cfg.overwrite and is_prepared(prepared_clip_dir(cache, cid), ds.clip(cid)):
            rows.append({"clip": cid, "status": "cached"})
        else:
            todo.append(cid)
    total = sum(ds.clip(c).n_frames for c in todo)
    workers = int(cfg.workers) if int(cfg.workers) > 0 else (os.cpu_count() or 1)
    with progress_bar(f"preparing {len(todo)} clips ({key})", total) as advance:
        if workers == 1 or len(todo) <= 1:
            for cid in todo:
                try:
                    rows.append(
                        _row(prepare_clip(ds.clip(cid), prepared_clip_dir(cache, cid), flow, fg, pcfg, advance))
                    )
                except FwstabError as err:
                    rows.append({"clip": cid, "status": "failed", "error": str(err)})
        else:
            jobs = (
                delayed(_prepare_one)(
                    ds.root, c, prepared_clip_dir(cache, c), cfg.motion.flow, cfg.motion.foreground, pcfg
                )
                for c in todo
            )
            for row, cid in zip(Parallel(n_jobs=workers, return_as="generator")(jobs), todo, strict=True):
                rows.append(row)
                advance(ds.clip(cid).n_frames)
    _print_summary(rows, cache)
    failed = [r for r in rows if r["status"] == "failed"]
    if failed:
        raise InputError(None, f"{len(failed)} of {len(rows)} clip(s) failed: " + "; ".join(r["error"] for r in failed))
    return cache


def prepare_dataset(root: str | Path, motion: Any, clips: list[str] | None = None, workers: int = 1) -> Path:
    """:func:`prepare` from Python: the dataset ``root`` (every clip, or the ids ``clips``) with the
    ``motion`` settings (a ``motion`` config node or dict: flow, foreground, prepare); returns the cache."""
    if isinstance(motion, DictConfig):
        motion = OmegaConf.to_container(motion, resolve=True)
    return prepare(
        OmegaConf.create(
            {
                "data": str(root),
                "splits": None,
                "clips": clips,
                "overwrite": False,
                "workers": int(workers),
                "shard": 0,
                "num_shards": 1,
                "motion": motion,
            }
        )
    )


def _print_summary(rows: list[dict], cache: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"prepare -> {cache}")
    for col in ("clip", "status", "seconds", "offset_ms", "confidence", "sync / error"):
        t.add_column(col)
    for r in rows:
        t.add_row(
            r["clip"],
            r["status"],
            str(r.get("seconds", "")),
            str(r.get("offset_ms", "")),
            str(r.get("confidence", "")),
            r.get("sync", r.get("error", "")),
        )
    Console(stderr=False, width=160).print(t)


main = hydra_app("prepare")(prepare)

if __name__ == "__main__":
    main()

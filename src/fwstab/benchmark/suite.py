"""``fwstab benchmark``: every stabilization method and the trained model with its ablations over
the test clips -> the paper's Table 2 (plus ground-truth columns and fps), its figures, and TensorBoard.

Examples::

    fwstab benchmark                                    # the synthetic FWStab-like test split
    fwstab benchmark data=data/mine                     # a dataset's test split
    fwstab benchmark clips=[data/gopro/clips/gopro]     # clip folders (e.g. imported real clips)
    fwstab benchmark +checkpoints.full=outputs/train/<run>/checkpoints/last.ckpt models=[full]
    fwstab benchmark workers=2                          # clips in parallel processes
    fwstab benchmark -m hydra/launcher=joblib num_shards=2 shard=0,1   # clips over a launcher,
    fwstab benchmark                                    # ... then one run collects the table

Steps:

1. **clips**: ``clips=[...]``, else the ``split`` of ``data``, else the embedded default (``default_data``:
   synthesized once, one clip per category), prepared once (flow, foreground, IMU sync); each stabilize call
   runs ``sync=auto`` as ``fwstab stabilize`` does (a clip long enough to split gets the whole-flight sync, which
   no cache stands in for; its time counts in the fps column);
2. **models**: ``models`` lists names (``full``, a ``conf/variant`` name such as ``online``, or a
   ``conf/ablation`` name); ``checkpoints`` maps a name to its checkpoint; ``full`` without one is the
   shipped weights (``use_shipped``); any other without one is trained now (``train_models``) with
   ``train_overrides`` (the shipped weights' recipe) into ``<work_dir>/models/<name>`` -- or reused from
   there on a later run;
3. **runs**: each (clip, method) is stabilized with the shared warp and zoom (``fwstab.stabilize``) and
   scored (:func:`fwstab.metrics.evaluate.evaluate_videos`: stability / distortion / crop, ground truth on
   synthetic clips); the input's features are computed once per clip and reused by every method. A result
   is kept in ``<work_dir>/results/<clip>/<method>.json`` and reused while its inputs are unchanged
   (``rerun=true`` redoes it). A failing method or clip is recorded as failed with its error; the others
   go on;
4. **report** (``report_dir``): ``README.md`` (the tables with the commit they came from), ``results.json``,
   ``table.csv`` and the figures (:mod:`fwstab.metrics.figures`), also written to TensorBoard
   (``<work_dir>/tb``).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import compose_config, hydra_app
from fwstab.data.cache import cache_dir, clip_dir, dataset_file, dataset_root_of, prepared_files
from fwstab.errors import FwstabError, InputError
from fwstab.io.atomic import write_text_atomic
from fwstab.utils.progress import progress_bar

MODEL_PREFIX = "model:"
#: part of every stored result's key: bump when the stabilize or metrics outputs change meaning, so older
#: results are recomputed (``rerun=true`` forces it at any time)
# 2: flow_only paths saved in one frame (its ground truth was wrong); 3: method=model's last frame;
# 4: x264 on frame threads (the SIFT metrics move with the bitstream); 5: the zoom limit's floor (paths held to
# max_zoom change where the real camera itself needs more); 6: the sync's two-band final estimate and method=model's
# windows at the run's offset
RESULTS_VERSION = 6


# ------------------------------------------------------------------------------------------- clips
def default_dataset(cfg: DictConfig) -> Path:
    """The embedded default test split, synthesized once into ``default_data.out``."""
    from fwstab.apps.synthesize import ensure_synthesized

    root = Path(cfg.default_data.out)
    if not (dataset_file(root)).exists() and int(cfg.num_shards) > 1:
        raise InputError(root, "the default dataset does not exist yet: run once without shards first")
    return ensure_synthesized(cfg.default_data, cfg.synth)


def benchmark_clips(cfg: DictConfig) -> list[tuple[Path, str]]:
    """``(clip folder, category)`` of every clip to benchmark; this shard's clips are prepared when they live
    in a dataset."""
    from fwstab.data.clip import Clip
    from fwstab.data.dataset import Dataset

    if cfg.clips:
        out = []
        for c in cfg.clips:
            clip = Clip.load(str(c))
            out.append((clip.dir, clip.meta.category or "unknown"))
        names = [c.name for c, _ in out]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InputError(
                None, f"clips=[...] has several clip folders named {', '.join(dup)} (results are per name)"
            )
        return out
    root = Path(cfg.data) if cfg.data else default_dataset(cfg)
    ds = Dataset.load(root)
    entries = [e for e in ds.entries if cfg.split in (None, "all") or e.split == cfg.split]
    if not entries:
        raise InputError(dataset_file(root), f"no clips in split {cfg.split!r}")
    mine = [e.id for i, e in enumerate(entries) if i % int(cfg.num_shards) == int(cfg.shard)]
    if cfg.prepare and mine:
        from fwstab.apps.prepare import prepare_dataset

        try:
            prepare_dataset(root, cfg.motion, mine, int(cfg.workers))
        except FwstabError as err:  # the failing clips' runs report their own errors; the others go on
            print(f"prepare: {err}", flush=True)
    return [(clip_dir(root, e.id), e.category or "unknown") for e in entries]


# ------------------------------------------------------------------------------------------ models
def ensure_models(cfg: DictConfig) -> dict[str, str | None]:
    """Checkpoint per model name; trains the missing ones (``train_models``) or leaves them None."""
    out: dict[str, str | None] = {}
    given = dict(cfg.checkpoints or {})
    unknown = sorted(set(given) - {str(m) for m in cfg.models or []})
    if unknown:
        raise InputError(None, f"checkpoints for models not in models=[...]: {', '.join(unknown)}")
    for name in cfg.models or []:
        name, ckpt = str(name), given.get(str(name))
        if ckpt:
            if not Path(str(ckpt)).is_file():
                raise InputError(ckpt, f"checkpoint for model {name!r} not found")
            out[name] = str(ckpt)
            continue
        if name == "full" and cfg.get("use_shipped", False):
            from fwstab.weights import shipped_checkpoint

            shipped = shipped_checkpoint().resolve()
            here = Path.cwd().resolve()
            out[name] = str(shipped.relative_to(here) if shipped.is_relative_to(here) else shipped)
            continue
        run = Path(cfg.work_dir) / "models" / str(name)
        last = run / "checkpoints" / "last.ckpt"
        done = run / "metrics.yaml"
        if last.is_file() and done.is_file():
            out[name] = str(last)
            continue
        if not cfg.train_models:
            out[name] = None
            continue
        if int(cfg.num_shards) > 1:
            raise InputError(
                run,
                f"model {name!r} is not trained yet: train the models before a sharded run (one run with "
                "num_shards=1, or fwstab train into this folder), or pass checkpoints / train_models=false",
            )
        from fwstab.apps.train import train

        overrides = [*_model_overrides(name), f"+out_dir={run}"]
        overrides += [str(o) for o in cfg.train_overrides]
        print(f"training model {name!r} -> {run} ({' '.join(overrides)})", flush=True)
        train(compose_config("train", overrides))
        write_text_atomic(run / "benchmark_train.json", json.dumps({"train_overrides": overrides}) + "\n")
        out[name] = str(last)
    return out


def _model_overrides(name: str) -> list[str]:
    """``full`` = the training defaults; a ``conf/variant`` name (``online``, ``paper``) or a ``conf/ablation``
    name is added as that group's option; anything else is refused."""
    import importlib.resources

    conf = importlib.resources.files("fwstab.conf")
    if name == "full":
        return []
    for group in ("variant", "ablation"):
        if (conf / group / f"{name}.yaml").is_file():
            return [f"+{group}={name}"]
    raise InputError(None, f"unknown model {name!r} (full, a conf/variant or a conf/ablation name)")


# -------------------------------------------------------------------------------------------- runs
def _key(parts: list[Any]) -> str:
    return hashlib.sha1(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _stat_key(p: Path, base: Path) -> list[Any]:
    st = p.stat()
    return [str(p.relative_to(base)), st.st_size, st.st_mtime_ns]


def _files(folder: Path) -> list[list[Any]]:
    return sorted(_stat_key(p, folder) for p in folder.rglob("*") if p.is_file())


def result_paths(work_dir: Path, clip: Path, method: str) -> tuple[Path, Path]:
    """``(result json, stabilized video)`` of one run."""
    safe = method.replace(":", "-").replace("/", "-")
    return work_dir / "results" / clip.name / f"{safe}.json", work_dir / "videos" / clip.name / f"{safe}.mp4"


def run_key(
    clip: Path, method: str, checkpoint: str | None, stabilize_overrides: list[str], features: dict[str, Any]
) -> str:
    """What a stored result depends on: every file of the clip (ground truth included), the prepare cache's
    sync results for it (the IMU offset the methods use), the checkpoint, the resolved stabilize config of
    the method (conf/ defaults included), the metric settings and :data:`RESULTS_VERSION`."""
    parts: list[Any] = [RESULTS_VERSION, _files(clip), method]
    root = dataset_root_of(clip)
    if root is not None:
        cache = cache_dir(root)
        parts.append(sorted(_stat_key(p, cache) for p in prepared_files(clip, "sync.yaml")))
    if checkpoint:
        parts.append(_stat_key(Path(checkpoint), Path(checkpoint).parent))
    over = [f"method={method}"] if not method.startswith(MODEL_PREFIX) else []
    scfg = OmegaConf.to_container(compose_config("stabilize", over + list(stabilize_overrides)), resolve=True)
    for k in ("input", "out", "hydra"):
        scfg.pop(k, None)
    parts.append(_without_targets(scfg))
    parts.append({k: v for k, v in features.items() if k not in ("workers", "cache_dir", "opencv_threads")})
    return _key(parts)


def _without_targets(node: Any) -> Any:
    """A config without its ``_target_`` keys: a result depends on a component's options, not on the module
    that implements it (moving code does not invalidate stored results)."""
    if isinstance(node, dict):
        return {k: _without_targets(v) for k, v in node.items() if k != "_target_"}
    if isinstance(node, list):
        return [_without_targets(v) for v in node]
    return node


def run_one(
    clip: Path,
    category: str,
    method: str,
    checkpoint: str | None,
    work_dir: Path,
    stabilize_overrides: list[str],
    features: dict[str, Any],
    rerun: bool = False,
) -> dict[str, Any]:
    """Stabilize + evaluate one clip with one method; the result dict (status ok or failed, never raises
    for bad input or a failing method). A stored result is reused while its :func:`run_key` holds (a failed
    one is always retried)."""
    from fwstab.apps.stabilize import method_and_options, options_for
    from fwstab.config import to_dataclass
    from fwstab.metrics.evaluate import evaluate_videos
    from fwstab.metrics.features import FeatureConfig
    from fwstab.metrics.report import flat_metrics
    from fwstab.stabilize.api import stabilize_source

    res_file, video = result_paths(work_dir, clip, method)
    try:
        key = run_key(clip, method, checkpoint, stabilize_overrides, features)
    except Exception as err:  # e.g. a clip folder or checkpoint that vanished
        key = None
        early = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    else:
        early = None
    if early is None and not rerun and res_file.is_file():
        try:
            old = json.loads(res_file.read_text())
            if old.get("key") == key and old.get("status") == "ok" and video.is_file():
                return old
        except (OSError, ValueError):
            pass
    from fwstab.benchmark.report import git_commit

    r: dict[str, Any] = {"clip": clip.name, "category": category, "method": method, "key": key, "commit": git_commit()}
    t0 = time.perf_counter()
    try:
        if early is not None:
            raise InputError(clip, early)
        video.parent.mkdir(parents=True, exist_ok=True)
        name = method[len(MODEL_PREFIX) :] if method.startswith(MODEL_PREFIX) else None
        base = ["overwrite=true", "path_plot=false"]
        if name is None:
            obj, options = method_and_options([*base, f"method={method}", *stabilize_overrides])
        else:
            if checkpoint is None:
                raise InputError(None, f"no checkpoint for model {name!r} (train_models=false)")
            from fwstab.methods.model import Model

            options = options_for([*base, *stabilize_overrides])
            obj = Model(checkpoint)
        sres = stabilize_source(clip, obj, video, options)
        seconds = time.perf_counter() - t0
        frames = sres.stats.frames
        ev = evaluate_videos(clip, video, to_dataclass(FeatureConfig, features, "features"))
        r.update(
            status="ok",
            error=None,
            metrics=flat_metrics(ev),
            fps=frames / seconds if seconds > 0 else None,
            frames=frames,
            seconds={"stabilize": round(seconds, 3), "evaluate": ev["seconds"]["total"]},
            video=str(video),
            notes=list(sres.notes) + list(ev.get("notes", [])),
        )
    except Exception as err:  # a failing method or clip is a row in the table, the others go on
        msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        r.update(status="failed", error=msg, metrics={}, fps=None)
    res_file.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(res_file, json.dumps(r, indent=2) + "\n")
    return r


def run_clip(clip: Path, category: str, methods: list[tuple[str, str | None]], cfg: dict[str, Any]) -> list[dict]:
    """Every method on one clip (in order; the input's features are cached after the first)."""
    return [
        run_one(
            clip,
            category,
            m,
            ck,
            Path(cfg["work_dir"]),
            list(cfg["stabilize_overrides"]),
            dict(cfg["features"]),
            bool(cfg["rerun"]),
        )
        for m, ck in methods
    ]


def method_list(cfg: DictConfig, models: dict[str, str | None]) -> list[tuple[str, str | None]]:
    return [(str(m), None) for m in cfg.methods] + [(MODEL_PREFIX + n, ck) for n, ck in models.items()]


# ------------------------------------------------------------------------------------------ driver
def benchmark(cfg: DictConfig) -> dict[str, Any]:
    """Run the benchmark as configured (``conf/benchmark.yaml``); returns the aggregated results."""
    from fwstab.metrics.report import aggregate, rich_table

    if int(cfg.num_shards) < 1 or not 0 <= int(cfg.shard) < int(cfg.num_shards):
        raise InputError(None, f"shard must be in [0, num_shards), got shard={cfg.shard} num_shards={cfg.num_shards}")
    clips = benchmark_clips(cfg)
    models = ensure_models(cfg)
    methods = method_list(cfg, models)
    plain = OmegaConf.to_container(cfg, resolve=True)
    mine = [c for i, c in enumerate(clips) if i % int(cfg.num_shards) == int(cfg.shard)]
    results: list[dict[str, Any]] = []
    workers = int(cfg.workers) if int(cfg.workers) > 0 else (os.cpu_count() or 1)
    with progress_bar(f"benchmark: {len(mine)} clips x {len(methods)} methods", len(mine) * len(methods)) as adv:
        if workers == 1 or len(mine) == 1:
            for clip, cat in mine:
                for m, ck in methods:
                    results.append(run_clip(clip, cat, [(m, ck)], plain)[0])
                    _say(results[-1])
                    adv(1)
        else:
            from joblib import Parallel, delayed

            jobs = (delayed(run_clip)(clip, cat, methods, plain) for clip, cat in mine)
            for rs in Parallel(n_jobs=min(workers, len(mine)), return_as="generator")(jobs):
                for r in rs:
                    _say(r)
                results.extend(rs)
                adv(len(rs))
    if int(cfg.num_shards) > 1:  # collect the other shards' finished results too
        results = collect(Path(cfg.work_dir), clips, methods, results, plain)
    agg = aggregate(results, [m for m, _ in methods])
    agg["models"] = models
    n_all = len(clips) * len(methods)
    title = f"benchmark: {len(agg['clips'])} clips, {len(methods)} methods ({len(results)}/{n_all} runs)"
    from rich.console import Console

    Console(width=200).print(rich_table(agg, title))
    if len(results) == n_all:
        from fwstab.benchmark.report import write_report

        write_report(cfg, agg, results, clips)
    else:
        print(f"{n_all - len(results)} runs not done yet (other shards): the report is written once all are")
    return agg


def _say(r: dict[str, Any]) -> None:
    if r["status"] != "ok":
        print(f"  {r['clip']} / {r['method']}: failed: {r['error']}", flush=True)


def collect(work_dir: Path, clips: list[tuple[Path, str]], methods: list[tuple[str, str | None]], have, cfg) -> list:
    """``have`` plus the other shards' stored results that are still valid (their :func:`run_key` holds)."""
    seen = {(r["clip"], r["method"]) for r in have}
    out = list(have)
    for clip, _ in clips:
        for m, ck in methods:
            f, _ = result_paths(work_dir, clip, m)
            if (clip.name, m) in seen or not f.is_file():
                continue
            r = json.loads(f.read_text())
            if r.get("key") == run_key(clip, m, ck, list(cfg["stabilize_overrides"]), dict(cfg["features"])):
                out.append(r)
    return out


main = hydra_app("benchmark")(benchmark)

if __name__ == "__main__":
    main()

"""``fwstab benchmark robustness``: every fault family against the methods, scored on the ground truth (no video).

Examples::

    fwstab benchmark robustness                                   # every family -> reports/robustness
    fwstab benchmark robustness 'families=[none,dropouts,clock]' clips_per_family=2
    fwstab benchmark robustness 'sets=[synth,footage]' footage_video=../shared/data/real/gopro-karma/karma.mp4

**Data**: per set (``sets``; ``datasets.<set>``: its folder and name, ``{family}`` filled in, and its
``fwstab synthesize`` overrides) and family (``families``, ``none`` the clean reference; a set's own
``families`` list narrows them), the faulted split, synthesized once when missing, exactly as ``fwstab
synthesize <overrides> synth/faults=<family> out=<folder> name=<name>``. The ``synth`` set is ``plan=benchmark``:
the clean benchmark test split's clip seeds, so clip ``k`` is the same flight in every family; ``footage`` is the
footage benchmark's recipe (``make report-footage``). Each clip is scored as a recording of its own (a link to
its folder outside the dataset, under ``work_dir``): no prepare cache is read or written, as ``fwstab stabilize``
meets a fresh flight; the model prepares it in a temporary folder shared by the rows of one family.

**Rows** (``rows``: name -> ``{method: <path spec>}`` or ``{checkpoint: <ckpt>}``, with ``repair: auto|off`` and
``prior: true``): planned as ``fwstab stabilize`` plans them (:mod:`fwstab.benchmark.pathlevel`: horizon lock,
zoom guard, zoom limit) after :func:`fwstab.stabilize.api.synced_source` with ``sync=auto`` (the estimate: the
whole-flight clock where the video splits into windows) and the row's ``repair`` (``auto``: the gyro repaired
from the video's frame rotations; ``off``: trusted). ``prior: true`` is the checkpoint's model with its network
zeroed (:class:`ModelPrior`). ``truth_rows`` are planned a second time on the true IMU clock
(:func:`fwstab.benchmark.pathlevel.clip_source` ``sync="truth"``: the fault truth's time map), named
``<row> @ sync=truth``: against the ``sync=auto`` row this separates the sync's error from the repair's.

**Oracles** (``oracles``: row names): for each, the best ground-truth attenuation any virtual path reaches on
that row's real camera (its sync and repair) inside a crop budget of the row's own largest zoom on the clip
(:func:`fwstab.benchmark.oracle.oracle_path`, ``oracle_iterations`` re-linearisations), named ``<row> oracle``:
an upper bound of every path with that row's real camera and crop, so its distance to the row is what any path
could still gain there. The oracle knows the truth: it is never a family's best row. Kept apart
(``<set>-<family>.oracle.json``): adding one replans only its row.

**Scores** per clip: :func:`fwstab.benchmark.pathlevel.plan_scores` (``attenuation_db``, ``deviation_deg``,
``crop``, ...), and for an IMU row ``sync_ms`` (:func:`sync_error_ms`: the RMS over the frames' mid-row times
of the true video time of the IMU sample the sync puts at each, minus the frame's) and ``repaired_spans``. A
row failing on a clip (bad input: one error line) is counted and its error kept; its means are over the clips
it ran on. Differences between rows or families are paired by clip (the clips both ran on).

**Output**: the report (:mod:`fwstab.benchmark.robustness_report`: ``report_dir``'s README.md, results.json,
table.csv, attenuation.png). Each family's results are kept as ``work_dir/<set>-<family>.json`` and reused by a
later run with the same rows, options and clips (``resume``): an interrupted run goes on where it stopped.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import hydra_app
from fwstab.benchmark.oracle import oracle_path, oracle_scores
from fwstab.benchmark.pathlevel import (
    Planned,
    checkpoint_method,
    clip_source,
    mean_of,
    mid_row_times,
    path_options,
    plan_scores,
    print_table,
    quiet,
    spec_method,
    true_clock,
)
from fwstab.benchmark.robustness_report import ORACLE, TRUTH
from fwstab.data.clip import Clip
from fwstab.data.dataset import Dataset, dataset_file
from fwstab.data.source import Source
from fwstab.errors import FwstabError, InputError
from fwstab.io.atomic import write_text_atomic
from fwstab.methods import Method
from fwstab.methods.model import Model
from fwstab.stabilize.api import output_size, plan_context, plan_with_zoom, synced_source
from fwstab.stabilize.options import StabilizeOptions

log = logging.getLogger(__name__)

REPAIRS = ("auto", "off")


class ModelPrior(Model):
    """``method=model`` with its network zeroed (``method.residual=0``): the correction ``Δ`` is the identity on
    the checkpoint's classical prior, so the plan is the prior path ``r ⊗ r_w^-1 ⊗ p`` (the zoom guard's
    fallback) and the real camera is not corrected; a network without a prior: the real camera."""

    def __init__(self, checkpoint: str, **kwargs: Any) -> None:
        super().__init__(checkpoint, **{**kwargs, "residual": 0.0})


@dataclass(frozen=True)
class Row:
    """One row of the tables: its method, the gyro repair (``auto`` | ``off``) and the sync (``auto`` | ``truth``)."""

    name: str
    method: Method
    repair: str = "auto"
    sync: str = "auto"

    @property
    def group(self) -> str:
        """The rows of one group share a clip's synced source: the same sync and repair give the same log."""
        kind = "model" if self.method.prepares_clip else "imu" if self.method.uses_imu else "free"
        return f"{kind}/{self.sync}/{self.repair}"


def build_rows(cfg: DictConfig) -> list[Row]:
    """The rows of ``cfg.rows`` and, for each name in ``cfg.truth_rows``, its ``sync=truth`` twin."""
    rows: list[Row] = []
    for name, spec in (cfg.rows or {}).items():
        spec = spec or {}
        unknown = sorted(set(spec) - {"method", "checkpoint", "repair", "prior"})
        if unknown or ("method" in spec) == ("checkpoint" in spec):
            raise InputError(None, f"rows.{name}: give method=<path spec> or checkpoint=<ckpt> (repair, prior)")
        repair = str(spec.get("repair", "auto"))
        if repair not in REPAIRS:
            raise InputError(None, f"rows.{name}: repair must be auto or off, got {repair!r}")
        if "method" in spec:
            method = spec_method(str(spec["method"]))
        elif spec.get("prior"):
            ckpt = Path(str(spec["checkpoint"]))
            if not ckpt.is_file():
                raise InputError(ckpt, f"checkpoint for {name!r} not found")
            method = ModelPrior(str(ckpt))
        else:
            method = checkpoint_method(str(name), spec["checkpoint"])
        rows.append(Row(str(name), method, repair))
    if not rows:
        raise InputError(None, "rows: nothing to score")
    by = {r.name: r for r in rows}
    for name in cfg.truth_rows or []:
        if name not in by:
            raise InputError(None, f"truth_rows: {name!r} is not one of the rows ({', '.join(by)})")
        if not by[name].method.uses_imu:
            raise InputError(None, f"truth_rows: {name!r} uses no IMU (no sync to replace by the truth)")
        rows.append(replace(by[name], name=f"{name}{TRUTH}", sync="truth"))
    return rows


# ------------------------------------------------------------------------------------------------- data
def set_families(cfg: DictConfig, name: str) -> list[str]:
    """The families of ``cfg.families`` the set ``name`` runs (its own ``families`` list narrows them)."""
    own = cfg.datasets[name].get("families")
    return [str(f) for f in cfg.families if own is None or f in own]


def fault_split(cfg: DictConfig, set_name: str, family: str) -> Path:
    """The set's faulted dataset of ``family``, synthesized once when missing (module docstring)."""
    from fwstab.apps.hydra_app import compose_config
    from fwstab.apps.synthesize import synthesize

    ds = cfg.datasets[set_name]
    root, name = Path(str(ds.root).format(family=family)), str(ds.name).format(family=family)
    if not dataset_file(root).exists():
        over = [*map(str, ds.overrides or []), f"synth/faults={family}", f"out={root}", f"name={name}"]
        log.info(f"synthesizing {root}: fwstab synthesize {' '.join(over)}")
        try:
            synth_cfg = compose_config("synthesize", over)
        except Exception as err:  # hydra raises several types; any of them is a config error here
            raise InputError(None, f"datasets.{set_name}: {' '.join(str(err).split())}") from None
        synthesize(synth_cfg)
    return root


def flights(root: Path, split: str, n: int | None, link_dir: Path) -> list[Clip]:
    """The first ``n`` clips (all: None) of ``split`` of the dataset ``root``, each loaded through a link in
    ``link_dir`` (outside any dataset: no prepare cache is found or written)."""
    clips = Dataset.load(root).clips(None if split == "all" else split)
    if not clips:
        raise InputError(dataset_file(root), f"no clips in split {split!r}")
    link_dir.mkdir(parents=True, exist_ok=True)
    out = []
    for c in clips[: None if n is None else int(n)]:
        link = link_dir / c.id
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(c.dir.resolve(), target_is_directory=True)
        clip = Clip.load(link)
        if not clip.has_gt:
            raise InputError(c.dir / "gt", "no ground truth: the robustness benchmark scores synthetic clips")
        out.append(clip)
    return out


# ------------------------------------------------------------------------------------------------ scoring
def sync_errors(src: Source, clip: Clip) -> np.ndarray:
    """Per frame (s), at the frames' mid-row times ``t``, the sync's error: the true video time of the IMU sample
    ``src``'s sync maps the frame to, minus ``t`` (where a negative step makes the log cover a stretch of video
    twice, either of the two samples measures the frame); frames in a step's gap, unmeasured, are left out."""
    t = mid_row_times(clip)
    clock = src.clip.meta.clock
    est = clock.to_imu(t) if clock is not None else t - float(src.time_offset)
    truth = true_clock(clip)
    err = np.where(np.isfinite(truth.to_imu(t)), truth.to_video(est) - t, np.nan)
    return err[np.isfinite(err)]


def sync_error_ms(src: Source, clip: Clip) -> float:
    """RMS (ms) of :func:`sync_errors` (NaN when no frame is measured)."""
    err = sync_errors(src, clip)
    return float(np.sqrt(np.mean(err**2)) * 1e3) if err.size else math.nan


def score_clip(
    clip: Clip, rows: list[Row], opts: StabilizeOptions, oracles: tuple[str, ...] = (), iterations: int = 8
) -> dict[str, dict[str, Any]]:
    """Every row planned and scored on ``clip`` (module docstring): ``{row: scores | {"error": line}}``, and
    ``<row> oracle`` for each row named in ``oracles``."""
    out: dict[str, dict[str, Any]] = {}
    loaded: dict[str, Source | FwstabError] = {}
    synced: dict[str, tuple[Source, tuple[int, int], list[str]] | FwstabError] = {}
    for row in rows:
        try:
            if row.sync not in loaded:
                try:
                    loaded[row.sync] = clip_source(clip, "truth" if row.sync == "truth" else "prepared")
                except FwstabError as err:
                    loaded[row.sync] = err
            src0 = loaded[row.sync]
            if isinstance(src0, FwstabError):
                raise src0
            row_opts = replace(opts, repair=row.repair, sync="meta" if row.sync == "truth" else "auto")
            if row.group not in synced:
                notes: list[str] = []
                try:
                    synced[row.group] = (*synced_source(src0, row.method, row_opts, notes), notes)
                except FwstabError as err:
                    synced[row.group] = err
            got = synced[row.group]
            if isinstance(got, FwstabError):
                raise got
            src, frames, notes = got
            ctx = plan_context(src, frames, row_opts)
            fit = plan_with_zoom(row.method, ctx, output_size(src, row_opts.output_size), row_opts)
            scores: dict[str, Any] = plan_scores(clip, Planned(ctx, fit))
            if row.method.uses_imu:
                scores |= {"sync_ms": sync_error_ms(src, clip), "repaired_spans": len(src.repaired_spans)}
                scores["notes"] = list(notes)
            out[row.name] = scores
            if row.name in oracles:
                out[row.name + ORACLE] = oracle_of(clip, Planned(ctx, fit), iterations)
        except FwstabError as err:
            out[row.name] = {"error": str(err)}
            if row.name in oracles:
                out[row.name + ORACLE] = {"error": str(err)}
    return out


def oracle_of(clip: Clip, planned: Planned, iterations: int) -> dict[str, Any]:
    """The oracle's scores on a planned row's real camera, inside the row's largest zoom (module docstring)."""
    max_zoom = max(1.0, float(np.max(planned.fit.zoom)))
    q_v, unheld = oracle_path(planned, max_zoom, iterations)
    return {**oracle_scores(clip, planned, q_v), "max_zoom": max_zoom, "unheld": unheld}


def run_family(
    clips: list[Clip],
    rows: list[Row],
    opts: StabilizeOptions,
    scratch: Path,
    oracles: tuple[str, ...] = (),
    iterations: int = 8,
) -> dict[str, Any]:
    """Every row (and oracle) on every clip of one family: ``{"clips", "seconds", "rows": {row: {"mean",
    "clips"}}}``; the model rows prepare in a temporary folder under ``scratch`` (removed at the end)."""
    per: dict[str, list[dict[str, Any]]] = {r.name: [] for r in rows}
    per |= {r.name + ORACLE: [] for r in rows if r.name in oracles}
    t0 = time.perf_counter()
    scratch.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="prepare-", dir=scratch) as tmp:
        for r in rows:
            r.method.scratch = Path(tmp)
        try:
            with quiet("fwstab.stabilize", "fwstab.methods", "fwstab.motion", "fwstab.imu"):
                for clip in clips:
                    got = score_clip(clip, rows, opts, oracles, iterations)
                    for name, scores in got.items():
                        per[name].append({"clip": clip.id, "category": clip.meta.category, **scores})
                    log.info(f"{clip.id}: " + ", ".join(_cell(n, s) for n, s in got.items()))
        finally:
            for r in rows:
                r.method.scratch = None
    return {
        "clips": [c.id for c in clips],
        "seconds": time.perf_counter() - t0,
        "rows": {name: {"mean": mean_of(rs), "clips": rs} for name, rs in per.items()},
    }


def _cell(name: str, scores: dict[str, Any]) -> str:
    return f"{name} failed" if "error" in scores else f"{name} {scores['attenuation_db']:.2f} dB"


# ------------------------------------------------------------------------------------------------- the run
def fingerprint(cfg: DictConfig, set_name: str, family: str) -> str:
    """What a family's results depend on (rows, options, clips, data recipe): a kept result is reused only when
    it matches."""
    keys = ("rows", "truth_rows", "split", "clips_per_family", "horizon_lock", "pitch_lock", "allow_partial", "warp")
    node = {k: OmegaConf.to_container(cfg[k], resolve=True) if OmegaConf.is_config(cfg[k]) else cfg[k] for k in keys}
    node["data"] = OmegaConf.to_container(cfg.datasets[set_name], resolve=True)
    node["family"] = family
    for spec in node["rows"].values():
        ck = (spec or {}).get("checkpoint")
        if ck and Path(str(ck)).is_file():
            spec["checkpoint_sha1"] = hashlib.sha1(Path(str(ck)).read_bytes()).hexdigest()
    return hashlib.sha1(json.dumps(node, sort_keys=True, default=str).encode()).hexdigest()


def stabilize_options(cfg: DictConfig) -> StabilizeOptions:
    """The plans' options (:func:`fwstab.benchmark.pathlevel.path_options`), sync=auto."""
    keys = ("horizon_lock", "pitch_lock", "allow_partial", "warp")
    return path_options(OmegaConf.create({**{k: cfg[k] for k in keys}, "sync": "prepared"}))


def benchmark_robustness(cfg: DictConfig) -> dict[str, Any]:
    """Every set x family x row (module docstring); writes the report and returns its results."""
    from fwstab.benchmark.report import git_commit
    from fwstab.benchmark.robustness_report import write_report

    unknown = sorted(set(cfg.sets) - set(cfg.datasets))
    if unknown:
        raise InputError(None, f"sets: {', '.join(unknown)} not in datasets ({', '.join(cfg.datasets)})")
    opts, rows = stabilize_options(cfg), build_rows(cfg)
    oracles = oracle_rows(cfg, rows)
    work = Path(str(cfg.work_dir))
    names = [r.name for r in rows]
    results: dict[str, Any] = {"rows": names + [n + ORACLE for n in names if n in oracles], "sets": {}}
    for set_name in cfg.sets:
        fams: dict[str, Any] = {}
        for family in set_families(cfg, set_name):
            key, kept = fingerprint(cfg, set_name, family), work / f"{set_name}-{family}.json"
            okey, okept = f"{key}:{sorted(oracles)}:{int(cfg.oracle_iterations)}", kept.with_suffix(".oracle.json")
            res, ores = _kept(cfg, kept, key), _kept(cfg, okept, okey) if oracles else None
            if res is None or (oracles and ores is None):
                root = fault_split(cfg, set_name, family)
                clips = flights(root, str(cfg.split), cfg.clips_per_family, work / "flights" / f"{set_name}-{family}")
                alone = res is not None  # the kept rows reused: only the oracles' rows are planned
                todo = [r for r in rows if r.name in oracles] if alone else rows
                log.info(f"{set_name} / {family}: {len(clips)} clips of {root}, {len(todo)} rows")
                got = run_family(clips, todo, opts, work, oracles, int(cfg.oracle_iterations))
                split = {n: got["rows"].pop(n) for n in list(got["rows"]) if n.endswith(ORACLE)}
                stamp = {"data": str(root), "commit": git_commit(), "clips": got["clips"], "seconds": got["seconds"]}
                if oracles:  # (its own seconds only when its rows were planned alone: else they are res's)
                    own = {"seconds": stamp["seconds"] if alone else 0.0, "rows": split}
                    ores = _keep(okept, {"fingerprint": okey, **stamp, **own})
                if res is None:
                    res = _keep(kept, {"fingerprint": key, **got, **stamp})
                _print(set_name, family, res)
            else:
                log.info(f"{set_name} / {family}: kept results reused ({kept})")
            if ores is not None:
                both = {"seconds": res["seconds"] + ores["seconds"], "commits": [res["commit"], ores["commit"]]}
                res = {**res, "rows": {**res["rows"], **ores["rows"]}, **both}
            fams[family] = res
        results["sets"][set_name] = fams
    write_report(cfg, results)
    return results


def oracle_rows(cfg: DictConfig, rows: list[Row]) -> tuple[str, ...]:
    """The rows of ``cfg.oracles``, each checked to be one of the rows."""
    names, known = tuple(str(n) for n in cfg.get("oracles") or []), [r.name for r in rows]
    for name in names:
        if name not in known:
            raise InputError(None, f"oracles: {name!r} is not one of the rows ({', '.join(known)})")
    return names


def _kept(cfg: DictConfig, path: Path, key: str) -> dict[str, Any] | None:
    """The kept results at ``path`` when ``resume`` and their fingerprint is ``key``."""
    if cfg.resume and path.is_file():
        old = json.loads(path.read_text())
        if old.get("fingerprint") == key:
            return old
    return None


def _keep(path: Path, res: dict[str, Any]) -> dict[str, Any]:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(res, indent=1, default=_json) + "\n")
    return res


def _json(v: Any) -> Any:
    return float(v) if isinstance(v, np.floating) else int(v) if isinstance(v, np.integer) else str(v)


def _print(set_name: str, family: str, res: dict[str, Any]) -> None:
    cols = (("atten dB", "attenuation_db"), ("dev deg", "deviation_deg"), ("crop", "crop"), ("sync ms", "sync_ms"))
    body = []
    for name, r in res["rows"].items():
        failed = sum("error" in c for c in r["clips"])
        body.append([name, len(r["clips"]) - failed, failed, *(r["mean"].get(k) for _, k in cols)])
    title = f"{set_name} / {family}: mean of {len(res['clips'])} clips ({res['seconds']:.0f} s)"
    print_table(title, ["row", "clips", "failed", *(h for h, _ in cols)], body)


main = hydra_app("benchmark_robustness")(benchmark_robustness)

if __name__ == "__main__":
    main()

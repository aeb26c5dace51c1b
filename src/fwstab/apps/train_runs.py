"""Where a training run logs, and the table that ends a sweep.

**TensorBoard.** Every run, single or one job of a ``-m`` sweep, logs under one root (``tensorboard.root``,
``logs/tensorboard``), in a folder named by the run's overrides (:func:`run_name`: ``ablation=fc_head``,
``ablation=concat_fusion,seed=1``; ``default`` for none), one subfolder per run folder of that name, so
``tensorboard --logdir logs/tensorboard`` shows single runs and sweeps side by side. Overrides that only say
where things go or how the run is carried out (``data``, ``out_dir``, ``ckpt_path``, ``trainer.*``, ``hydra.*``,
...) do not name a run; a long name keeps its first items and a hash of the whole.

**Sweep summary.** Each job of a sweep drops ``runs/<job number>.yaml`` (its name, run folder and
``metrics.yaml``) into the sweep folder; :class:`SweepSummary` (a Hydra callback, ``conf/train.yaml``) reads them
when the sweep ends and prints one row per run with its validation figures (and test, whole-clip scores where
present), also written to ``<sweep dir>/summary.md``. A job that failed has no row file and is listed as failed.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import yaml

log = logging.getLogger(__name__)

#: override keys that say where data and outputs go or how a run is carried out, not what is trained (they do not
#: name a run)
PLACE_KEYS = (
    "data",
    "out_dir",
    "ckpt_path",
    "default_data.out",
    "default_data.name",
    "default_data.workers",
    "tensorboard",
    "trainer",
    "motion.prepare",
    "loader.num_workers",
    "test_after_fit",
    "final_eval",
    "clip_scores",
    "checkpoints",
)
#: a run name longer than this keeps its first items and a hash of the rest (file names have limits)
MAX_NAME = 96

#: (metrics.yaml section, key, column header) of the summary
COLUMNS = (
    ("val", "val/attenuation_db", "val dB"),
    ("val", "val/jitter_deg_s", "val jitter deg/s"),
    ("val", "val/deviation_deg", "val dev deg"),
    ("test", "test/attenuation_db", "test dB"),
    ("clip_scores_val", "model", "val clips dB"),
    ("clip_scores_test", "model", "test clips dB"),
)


def run_name(overrides: list[str]) -> str:
    """A run's folder name from its Hydra overrides (``+ablation=fc_head`` -> ``ablation=fc_head``; ``/`` of a
    config group -> ``.``; keys sorted; :data:`PLACE_KEYS` and ``hydra.*`` left out; none -> ``default``)."""
    items = []
    for o in overrides:
        key, sep, value = o.lstrip("+~").partition("=")
        if not sep or key.startswith("hydra") or any(key == k or key.startswith(k + ".") for k in PLACE_KEYS):
            continue
        items.append(f"{key.replace('/', '.')}={value.replace('/', '-').replace(' ', '')}")
    name = ",".join(sorted(items)) or "default"
    if len(name) > MAX_NAME:
        import hashlib

        digest = hashlib.sha1(name.encode()).hexdigest()[:8]
        name = name[: MAX_NAME - 9].rstrip(",") + "~" + digest
    return name


def hydra_overrides() -> list[str]:
    """The overrides that name the running Hydra job: its task overrides ([] outside Hydra); in a sweep only
    those of the swept keys (what tells its runs apart), as :class:`SweepSummary` recorded them at the start."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return []
    hc = HydraConfig.get()
    task = list(hc.overrides.task)
    swept_file = Path(str(hc.sweep.dir)) / "swept.yaml"
    if str(hc.mode) == "RunMode.MULTIRUN" and swept_file.is_file():
        swept = set(yaml.safe_load(swept_file.read_text()) or [])
        return [o for o in task if o.lstrip("+~").partition("=")[0] in swept]
    return task


def swept_keys(overrides: list[str]) -> list[str]:
    """The keys of a sweep's command line that take several values (``+ablation=fc_head,concat_fusion``)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    return [
        o.get_key_element().lstrip("+~")
        for o in OverridesParser.create().parse_overrides(overrides)
        if o.is_sweep_override()
    ]


def record_sweep_job(name: str, run_dir: Path, metrics_file: Path) -> None:
    """In a multirun, the row file :class:`SweepSummary` reads (nothing in a single run)."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized() or HydraConfig.get().mode != RunMode.MULTIRUN:
        return
    hc = HydraConfig.get()
    rows = Path(hc.sweep.dir) / "runs"
    rows.mkdir(parents=True, exist_ok=True)
    row = {"name": name, "run_dir": str(run_dir), "metrics": str(metrics_file)}
    (rows / f"{hc.job.num}.yaml").write_text(yaml.safe_dump(row))


def _value(metrics: dict[str, Any], section: str, key: str) -> float | None:
    sec = metrics.get(section) or {}
    v = sec.get(key)
    if isinstance(v, dict):  # clip scores: {method: {attenuation_db: ...}}
        v = v.get("attenuation_db")
    return float(v) if isinstance(v, int | float) else None


def summary_rows(sweep_dir: Path, jobs: int | None = None) -> list[dict[str, Any]]:
    """One dict per job of the sweep in ``sweep_dir`` (``name``, ``status``, ``run_dir`` and the columns)."""
    rows = []
    files = {int(p.stem): p for p in (sweep_dir / "runs").glob("*.yaml") if p.stem.isdigit()}
    for num in range(max(jobs or 0, max(files, default=-1) + 1)):
        if num not in files:
            rows.append({"job": num, "name": "?", "status": "failed (no metrics)"})
            continue
        row = yaml.safe_load(files[num].read_text())
        metrics_path = Path(row["metrics"])
        metrics = yaml.safe_load(metrics_path.read_text()) if metrics_path.is_file() else None
        out = {"job": num, "name": row["name"], "run_dir": row["run_dir"], "status": "ok" if metrics else "failed"}
        for section, key, header in COLUMNS:
            out[header] = _value(metrics or {}, section, key)
        rows.append(out)
    return rows


def summary_markdown(rows: list[dict[str, Any]]) -> str:
    headers = [h for _, _, h in COLUMNS if any(r.get(h) is not None for r in rows)]
    lines = ["| job | run | status | " + " | ".join(headers) + " |", "|" + "---|" * (3 + len(headers))]
    for r in rows:
        cells = ["" if r.get(h) is None else f"{r[h]:.2f}" for h in headers]
        lines.append(f"| {r['job']} | {r['name']} | {r['status']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


try:
    from hydra.experimental.callback import Callback
except ImportError:  # pragma: no cover - hydra always ships it
    Callback = object  # type: ignore[assignment,misc]


class SweepSummary(Callback):  # type: ignore[misc]
    """Hydra callback: at the start of a ``fwstab train -m`` sweep, the swept keys (which name its runs); at its
    end, the table of each run's validation figures."""

    def on_multirun_start(self, config: Any, **kwargs: Any) -> None:
        sweep_dir = Path(str(config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        keys = swept_keys(list(config.hydra.overrides.task))
        (sweep_dir / "swept.yaml").write_text(yaml.safe_dump(keys))

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        sweep_dir = Path(str(config.hydra.sweep.dir))
        rows = summary_rows(sweep_dir)
        if not rows:
            return
        text = summary_markdown(rows)
        (sweep_dir / "summary.md").write_text(text)
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"sweep {sweep_dir}")
        for h in text.splitlines()[0].strip("| ").split(" | "):
            table.add_column(h)
        for line in text.splitlines()[2:]:
            table.add_row(*line.strip("| ").split(" | "))
        Console(width=200).print(table)
        log.info(f"wrote {sweep_dir / 'summary.md'}")

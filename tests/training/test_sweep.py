"""TensorBoard you can compare: run folders named by their overrides under one root, and a sweep that ends with
a table of each run's validation figures."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from _shared import tiny_prepared_dataset
from fwstab.apps.train_runs import run_name, summary_markdown, summary_rows


def test_a_run_is_named_by_what_it_changes():
    assert run_name([]) == "default"
    assert run_name(["+ablation=fc_head"]) == "ablation=fc_head"
    assert run_name(["seed=1", "+ablation=concat_fusion", "data=data/mine", "out_dir=/x", "hydra.run.dir=/y"]) == (
        "ablation=concat_fusion,seed=1"
    )
    assert run_name(["training/stages=single", "default_data.out=data/a"]) == "training.stages=single"
    assert run_name(["ckpt_path=runs/a/last.ckpt", "trainer.max_epochs=3", "final_eval=false"]) == "default"
    long = run_name([f"losses.weights.term{i}=0.5" for i in range(20)])
    assert len(long) <= 96 and long.startswith("losses.weights.term0=0.5,") and "~" in long
    assert long != run_name([f"losses.weights.term{i}=0.5" for i in range(21)])  # the hash tells them apart


def test_the_summary_lists_every_job_and_a_failed_one(tmp_path):
    for num, (name, att) in enumerate([("ablation=fc_head", 30.5), ("ablation=concat_fusion", 29.25)]):
        run = tmp_path / f"run{num}"
        run.mkdir()
        metrics = {"val": {"val/attenuation_db": att, "val/jitter_deg_s": 10.0 + num}}
        (run / "metrics.yaml").write_text(yaml.safe_dump(metrics))
        (tmp_path / "runs").mkdir(exist_ok=True)
        row = {"name": name, "run_dir": str(run), "metrics": str(run / "metrics.yaml")}
        (tmp_path / "runs" / f"{num}.yaml").write_text(yaml.safe_dump(row))
    rows = summary_rows(tmp_path, jobs=3)
    assert [r["status"] for r in rows] == ["ok", "ok", "failed (no metrics)"]
    assert rows[0]["val dB"] == 30.5 and rows[1]["val jitter deg/s"] == 11.0
    md = summary_markdown(rows).splitlines()
    assert md[0] == "| job | run | status | val dB | val jitter deg/s |"
    assert md[3] == "| 1 | ablation=concat_fusion | ok | 29.25 | 11.00 |"


@pytest.fixture(scope="module")
def sweep_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep") / "ds"
    return tiny_prepared_dataset(
        root, ["splits.train=2", "splits.val=1", "splits.test=0", "synth.video.duration_s=1.0"]
    )


def test_a_sweep_logs_beside_single_runs_and_ends_with_its_table(sweep_data, tmp_path):
    """`fwstab train -m +ablation=fc_head,concat_fusion`: both runs' TensorBoard folders under one root, named by
    their overrides, and <sweep dir>/summary.md with one row per run."""
    root, _ = sweep_data
    args = [
        sys.executable, "-m", "fwstab", "train", "-m", "+ablation=fc_head,concat_fusion", f"data={root}",
        "window.length=12", "window.stride=6", "loader.batch_size=2", "model.dim=32", "test_after_fit=false",
        "final_eval=false", "clip_scores=false", "motion/flow=farneback", "motion.prepare.store_size=[32,56]",
        "motion.prepare.frames_size=[32,56]", "motion.prepare.working_width=160", "trainer.enable_progress_bar=false",
        "training.stages=[{name: s, steps: 3, lr: 1.0e-3, losses: [smoothness]}]", f"hydra.sweep.dir={tmp_path / 'sw'}",
    ]  # fmt: skip
    r = subprocess.run(args, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    tb = tmp_path / "logs" / "tensorboard"
    assert sorted(p.name for p in tb.iterdir()) == ["ablation=concat_fusion", "ablation=fc_head"]
    assert all(list(p.rglob("events.out.tfevents.*")) for p in tb.iterdir())
    summary = (tmp_path / "sw" / "summary.md").read_text().splitlines()
    assert (
        len(summary) == 4 and "ablation=fc_head | ok |" in summary[2] and "ablation=concat_fusion | ok |" in summary[3]
    )
    assert "val dB" in summary[0] and "val dB" in r.stdout
    said = r.stdout + r.stderr  # the dependencies' noise is filtered, the bar's total is the schedule's
    assert "litlogger" not in said and "GPU available" not in said and "is deprecated" not in said, said[-3000:]
    assert "Epoch 0/-" not in said

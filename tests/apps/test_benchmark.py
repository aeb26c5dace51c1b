"""``fwstab.benchmark``: aggregation into the Table 2 shape, failures reported as rows, and a tiny end-to-end
run (synthesized test split, two methods, a model without checkpoint, a corrupt clip) writing the report."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

from fwstab.benchmark.suite import benchmark
from fwstab.metrics.report import aggregate, category_table, flat_metrics, markdown_table, table_rows


def _r(clip, method, cat="roll", status="ok", **m):
    metrics = {"stability": None, "distortion": None, "cropping": None, **m}
    return {"clip": clip, "category": cat, "method": method, "status": status, "metrics": metrics,
            "fps": 100.0 if status == "ok" else None, "error": None if status == "ok" else "boom"}  # fmt: skip


def test_flat_metrics_from_an_evaluate_result():
    res = {
        "stability": {"min": 0.8, "mean": 0.9},
        "distortion": {"min": 0.95, "mean": 0.99},
        "cropping": {"mean": 0.85},
        "failed_pairs": {"total": 3},
        "ground_truth": None,
    }
    f = flat_metrics(res)
    assert f["stability"] == 0.8 and f["stability_mean"] == 0.9 and f["cropping"] == 0.85
    assert f["failed_pairs"] == 3.0 and f["jitter_deg_s"] is None


def test_aggregate_means_failures_and_categories():
    rs = [
        _r("a", "m1", "roll", stability=0.8, distortion=0.9, cropping=0.7, jitter_deg_s=10.0, input_jitter_deg_s=100.0),
        _r("b", "m1", "sky", stability=0.6, distortion=0.7, cropping=0.9, jitter_deg_s=30.0, input_jitter_deg_s=100.0),
        _r("a", "m2", "roll", stability=0.9, distortion=1.0, cropping=1.0),
        _r("b", "m2", "sky", status="failed"),
        _r("a", "m3", "roll", status="failed"),
    ]
    agg = aggregate(rs)
    m1, m2, m3 = (agg["overall"][m] for m in ("m1", "m2", "m3"))
    assert m1["stability"] == pytest.approx(0.7) and m1["distortion"] == pytest.approx(0.8)
    assert m1["cropping"] == pytest.approx(0.8) and m1["jitter_deg_s"] == pytest.approx(20.0)
    assert m1["attenuation_of_mean_db"] == pytest.approx(20 * __import__("math").log10(5.0))
    assert (m2["clips"], m2["failed"]) == (1, 1) and m2["stability"] == 0.9  # mean over the clips it ran on
    assert m3["clips"] == 0 and m3["errors"] == ["a: boom"]
    assert agg["categories"]["sky"]["m1"]["stability"] == pytest.approx(0.6)
    rows = {r[0]: r for r in table_rows(agg)}
    assert rows["m1"][1] == "0.700"
    assert "m2 (1 failed)" in rows
    assert rows["m3"][1] == "failed: a: boom"
    md = markdown_table(agg)
    assert md.count("\n") == 1 + 3 and "| m3 | failed: a: boom |" in md
    assert "| m1 | 0.800 | 0.600 |" in category_table(agg)  # categories sorted: roll, sky
    odd = aggregate([{**_r("c", "m", None, stability=0.5, jitter_deg_s=0.0, input_jitter_deg_s=10.0)}])
    assert list(odd["categories"]) == ["unknown"] and odd["overall"]["m"]["attenuation_of_mean_db"] > 100


@pytest.fixture(scope="module")
def bench_cfg(tmp_path_factory):
    d = tmp_path_factory.mktemp("bench")

    def make(overrides):
        GlobalHydra.instance().clear()
        with initialize_config_module("fwstab.conf", version_base="1.3"):
            return compose(
                "benchmark",
                overrides=[
                    "synth/video=small",
                    "synth.video.duration_s=1.0",
                    f"default_data.out={d / 'data'}",
                    "default_data.splits={test: 2}",
                    "default_data.categories=[roll, sky]",
                    f"work_dir={d / 'work'}",
                    f"report_dir={d / 'report'}",
                    "methods=[none, gyroflow_default]",
                    "models=[full]",
                    "train_models=false",
                    "use_shipped=false",
                    "figures.frames=[5, 30]",
                    "tensorboard=true",
                    *overrides,
                ],
            )

    from fwstab.benchmark.suite import default_dataset

    default_dataset(make([]))  # every test below can rely on the data, in any order
    return d, make


def test_tiny_benchmark_end_to_end(bench_cfg, monkeypatch):
    d, make = bench_cfg
    agg = benchmark(make([]))
    assert agg["methods"] == ["none", "gyroflow_default", "model:full"]
    g, n = agg["overall"]["gyroflow_default"], agg["overall"]["none"]
    assert g["clips"] == 2 and n["clips"] == 2
    assert g["attenuation_db"] > 10 and abs(n["attenuation_db"]) < 1  # the ground truth tells them apart
    assert g["jitter_deg_s"] < 0.3 * n["jitter_deg_s"]
    assert 0 < g["stability"] <= 1 and 0 < g["cropping"] < 1 and g["fps"] > 0
    m = agg["overall"]["model:full"]
    assert m["clips"] == 0 and "no checkpoint" in m["errors"][0]
    report = d / "report"
    md = (report / "README.md").read_text()
    assert "| gyroflow_default |" in md and "failed: " in md and "computed at commit" in md
    for f in ("categories.png", "trajectories.png", "imu.png", "frames.png", "results.json", "table.csv"):
        assert (report / f).stat().st_size > 0, f
    assert len(list((d / "work" / "tb" / "report").glob("events.out.tfevents.*"))) == 1
    runs = json.loads((report / "results.json").read_text())["runs"]
    assert len(runs) == 6

    # a second run reuses every stored result (no stabilizing), unless the clip changed
    import fwstab.stabilize.api as api

    def refuse(*_a, **_k):
        raise AssertionError("a stored result was recomputed")

    monkeypatch.setattr(api, "stabilize_source", refuse)
    again = benchmark(make([]))
    assert again["overall"]["gyroflow_default"]["stability"] == g["stability"]


def test_a_corrupt_clip_is_reported_and_the_others_finish(bench_cfg, tmp_path):
    d, make = bench_cfg
    src = d / "data" / "clips"
    clips = sorted(p for p in src.iterdir() if p.is_dir())
    bad = tmp_path / "bad-clip"
    shutil.copytree(clips[0], bad)
    data = (bad / "video.mp4").read_bytes()
    (bad / "video.mp4").write_bytes(data[: len(data) // 3])
    meta = yaml.safe_load((bad / "meta.yaml").read_text())
    assert meta["video"] == "video.mp4"
    cfg = make([f"clips=[{bad},{clips[1]}]", "methods=[gyroflow_default]", f"report_dir={tmp_path / 'r'}"])
    agg = benchmark(cfg)
    row = agg["overall"]["gyroflow_default"]
    assert row["clips"] == 1 and row["failed"] == 1
    assert "bad-clip" in row["errors"][0] and "video" in row["errors"][0]
    assert "gyroflow_default (1 failed)" in (tmp_path / "r" / "README.md").read_text()
    assert Path(src / clips[0].name / "video.mp4").read_bytes() != data[: len(data) // 3]  # input untouched


def test_models_and_checkpoints_are_checked(bench_cfg, tmp_path):
    from fwstab.benchmark.suite import ensure_models
    from fwstab.errors import InputError

    _, make = bench_cfg
    with pytest.raises(InputError, match="not in models"):
        ensure_models(make(["models=[full]", "+checkpoints.fc_head=x.ckpt"]))
    with pytest.raises(InputError, match="not found") as e:
        ensure_models(make(["models=[full]", f"+checkpoints.full={tmp_path / 'missing.ckpt'}"]))
    assert "missing.ckpt" in str(e.value)
    assert ensure_models(make(["models=[full, fc_head]", "train_models=false"])) == {"full": None, "fc_head": None}


def test_full_is_the_shipped_weights_and_variants_train_as_their_group(bench_cfg, tmp_path, monkeypatch):
    from fwstab import weights
    from fwstab.benchmark.suite import _model_overrides, ensure_models
    from fwstab.errors import InputError

    _, make = bench_cfg
    monkeypatch.setattr(weights, "WEIGHTS_DIR", tmp_path)
    (tmp_path / "full.ckpt").write_bytes(b"x")
    got = ensure_models(make(["models=[full, online]", "train_models=false", "use_shipped=true"]))
    assert got == {"full": str(tmp_path / "full.ckpt"), "online": None}
    assert _model_overrides("full") == [] and _model_overrides("online") == ["+variant=online"]
    assert _model_overrides("paper") == ["+variant=paper"] and _model_overrides("fc_head") == ["+ablation=fc_head"]
    with pytest.raises(InputError, match="unknown model 'fancy'"):
        _model_overrides("fancy")


def test_throughput_overrides_survive_the_child_command_line():
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from fwstab.benchmark.throughput import _quoted

    items = ["warp.map_step=32", "encoder.preset='fast'"]
    arg = "stabilize_overrides=[" + ",".join(_quoted(s) for s in items) + "]"
    (o,) = OverridesParser.create().parse_overrides([arg])
    assert o.value() == items


def test_sharded_runs_then_one_collects(bench_cfg, monkeypatch):
    d, make = bench_cfg
    sh = ["num_shards=2", f"work_dir={d / 'work-sharded'}", f"report_dir={d / 'sharded'}"]
    first = benchmark(make([*sh, "shard=0"]))
    assert len(first["clips"]) == 1 and not (d / "sharded" / "README.md").exists()  # half the runs: no report
    second = benchmark(make([*sh, "shard=1"]))
    assert len(second["clips"]) == 2 and (d / "sharded" / "README.md").is_file()  # the last shard collects
    with pytest.raises(Exception, match="not trained yet"):
        benchmark(make([*sh, "shard=0", "train_models=true"]))
    # after a change that invalidates the stored results, a shard does not count the other's stale ones
    import fwstab.benchmark.suite as B

    monkeypatch.setattr(B, "RESULTS_VERSION", B.RESULTS_VERSION + 100)
    again = benchmark(make([*sh, "shard=0", f"report_dir={d / 'sharded-2'}"]))
    assert len(again["clips"]) == 1 and not (d / "sharded-2" / "README.md").exists()


def test_a_clip_failing_prepare_does_not_stop_the_others(bench_cfg, tmp_path):
    d, make = bench_cfg
    data = tmp_path / "data"
    shutil.copytree(d / "data", data, ignore=shutil.ignore_patterns("cache"))
    bad = sorted(p for p in (data / "clips").iterdir() if p.is_dir())[0]
    lines = (bad / "imu.csv").read_text().splitlines()
    (bad / "imu.csv").write_text("\n".join(lines[: len(lines) // 3]) + "\n")  # IMU ends a third into the video
    agg = benchmark(make([f"data={data}", "methods=[gyroflow_default]", f"work_dir={tmp_path / 'w'}",
                          f"report_dir={tmp_path / 'r'}"]))  # fmt: skip
    row = agg["overall"]["gyroflow_default"]
    assert row["clips"] == 1 and row["failed"] == 1 and bad.name in row["errors"][0]


def test_clips_over_a_hydra_launcher(bench_cfg, tmp_path):
    """`-m hydra/launcher=joblib num_shards=2 shard=0,1`: two jobs, one clip each; the later collects."""
    import subprocess
    import sys

    d, _ = bench_cfg
    data = d / "data"
    assert (data / "dataset.yaml").is_file()  # from the end-to-end test's fixture
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "fwstab.benchmark",
            "-m",
            "hydra/launcher=joblib",
            f"data={data}",
            "methods=[none]",
            "models=[]",
            "num_shards=2",
            "shard=0,1",
            f"work_dir={tmp_path / 'work'}",
            f"report_dir={tmp_path / 'report'}",
            "tensorboard=false",
            f"hydra.sweep.dir={tmp_path / 'sweep'}",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    results = sorted(p.parent.name for p in (tmp_path / "work" / "results").glob("*/none.json"))
    assert len(results) == 2
    runs = json.loads((tmp_path / "report" / "results.json").read_text())["runs"]
    assert sorted(x["clip"] for x in runs) == results and all(x["status"] == "ok" for x in runs)

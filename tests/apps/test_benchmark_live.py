"""``fwstab benchmark live``: the path-quality table end to end on one tiny clip, and the generated report."""

from __future__ import annotations

import json

import pytest

from fwstab.apps.hydra_app import compose_config


def test_the_quality_rows_and_the_report(tmp_path):
    from fwstab.benchmark.live import benchmark_live

    cfg = compose_config(
        "benchmark_live",
        [
            "latency=false",
            "quality=true",
            "quality_clips=1",
            "quality_video={width: 160, height: 90, duration_s: 1.5}",
            "quality_zooms=[1.25]",
            "paths=[adaptive]",
            "lookaheads=[0,6]",
            "crops=[keeper]",
            "model_rows=false",
            f"cache_dir={tmp_path / 'bench'}",
            f"report_dir={tmp_path / 'report'}",
            "regenerate=make report-live",
        ],
    )
    out = benchmark_live(cfg)
    rows = dict(out["quality"])
    assert set(rows) == {"offline gyroflow_default", "offline causal L=3", "live adaptive (keeper) L=0 zoom 1.25",
                         "live adaptive (keeper) L=6 zoom 1.25"}  # fmt: skip
    for name, r in rows.items():
        assert r["attenuation_db"] > 3.0, (name, r)  # every path removes shake from a synthetic flight
    assert rows["live adaptive (keeper) L=6 zoom 1.25"]["crop"] == pytest.approx(0.8)
    # seeing 6 frames ahead smooths at least as well as seeing none
    l6, l0 = rows["live adaptive (keeper) L=6 zoom 1.25"], rows["live adaptive (keeper) L=0 zoom 1.25"]
    assert l6["jitter_deg_s"] <= l0["jitter_deg_s"] and l6["over"] == l0["over"] == 0
    readme = (tmp_path / "report" / "README.md").read_text()
    assert "Regenerate with `make report-live`" in readme and "## Path quality against offline" in readme
    att = rows["offline gyroflow_default"]["attenuation_db"]
    assert f"| offline gyroflow_default | {att:.2f} |" in readme
    assert "## Latency" not in readme  # not measured in this run
    saved = json.loads((tmp_path / "report" / "results.json").read_text())
    assert saved["quality"][0][0] == "offline gyroflow_default" and saved["command"].startswith("fwstab benchmark live")


def test_the_model_rows_beside_the_classical_ones(tmp_path):
    """``model_rows=true``: offline ``method=model`` (with and without its zoom guard) and the live model's replay
    with the shipped online weights; the plain live path stays within half a degree of the offline network's path
    before the clip's last 3T/2 frames."""
    from fwstab.benchmark.live import benchmark_live

    cfg = compose_config(
        "benchmark_live",
        ["latency=false", "quality=true", "quality_clips=1", "quality_video={width: 160, height: 90, duration_s: 1.5}",
         "quality_zooms=[1.25]", "paths=[plain]", "lookaheads=[3]", "model_lookaheads=[3]",
         f"cache_dir={tmp_path / 'bench'}", f"report_dir={tmp_path / 'report'}"],
    )  # fmt: skip
    rows = dict(benchmark_live(cfg)["quality"])
    assert set(rows) == {"offline gyroflow_default", "offline causal L=3", "live plain L=3 zoom 1.25",
                         "offline model (online weights)", "offline model, no zoom guard",
                         "live model plain L=3 zoom 1.25"}  # fmt: skip
    live = rows["live model plain L=3 zoom 1.25"]
    assert live["attenuation_db"] > 3.0 and live["crop"] == pytest.approx(0.8)
    assert 0.0 < live["vs_offline_max_head"] < 0.5 and live["vs_offline_mean"] < 1.0, live
    readme = (tmp_path / "report" / "README.md").read_text()
    assert (
        "## The live model against offline `method=model`" in readme and "| live model plain L=3 zoom 1.25 |" in readme
    )


def test_the_quality_rows_on_a_datasets_test_split(tmp_path, synthetic_clip):
    """``quality_data=<dataset>``: the rows on its ``quality_split`` clips only (here the generated quality clip
    as the test split, another clip as val): the figures of the generated run, and the report names the data."""
    import shutil

    from fwstab.benchmark.live import benchmark_live
    from fwstab.data.dataset import ClipEntry, clip_dir, write_dataset_yaml
    from fwstab.synth.generate import ClipSpec, VideoConfig

    common = ["latency=false", "quality=true", "quality_clips=1", "quality_zooms=[1.25]", "paths=[adaptive]",
              "lookaheads=[3]", "crops=[keeper]", "model_rows=false", f"cache_dir={tmp_path / 'bench'}",
              "quality_video={width: 160, height: 90, duration_s: 1.5}"]  # fmt: skip
    generated = dict(benchmark_live(compose_config("benchmark_live", common))["quality"])
    root = tmp_path / "ds"
    (made,) = (tmp_path / "bench" / "live-quality").iterdir()
    other = synthetic_clip(ClipSpec("roll", 21, VideoConfig(width=192, height=108, fps=60.0, duration_s=1.5)))
    for cid, src in (("test-000-architecture", made), ("val-000-roll", other)):
        shutil.copytree(src, clip_dir(root, cid))
    entries = [ClipEntry("test-000-architecture", "test", "architecture"), ClipEntry("val-000-roll", "val", "roll")]
    write_dataset_yaml(root, "tiny", entries)
    over = [*common, f"quality_data={root}", f"report_dir={tmp_path / 'report'}"]
    out = benchmark_live(compose_config("benchmark_live", over))
    assert out["quality_clips"] == 1 and dict(out["quality"]) == generated
    assert generated["offline gyroflow_default"]["attenuation_db"] > 3.0
    readme = (tmp_path / "report" / "README.md").read_text()
    assert f"The 1 test clips of `{root}`; offline rows" in readme
    write_dataset_yaml(root, "tiny", [ClipEntry("val-000-roll", "test", "roll")])  # the other clip as the test split
    over = [*common, f"quality_data={root}", f"cache_dir={tmp_path / 'fresh'}", "model_rows=true", "paths=[plain]",
            "model_lookaheads=[3]"]  # fmt: skip
    rows = dict(benchmark_live(compose_config("benchmark_live", over))["quality"])
    assert rows["live model plain L=3 zoom 1.25"]["attenuation_db"] > 3.0
    att = [r["offline gyroflow_default"]["attenuation_db"] for r in (rows, generated)]
    assert abs(att[0] - att[1]) > 1.0, att  # (15.9 against 26.5 dB here)

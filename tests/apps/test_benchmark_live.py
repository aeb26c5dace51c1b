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
            "model_rows=false",
            f"cache_dir={tmp_path / 'bench'}",
            f"report_dir={tmp_path / 'report'}",
            "regenerate=make report-live",
        ],
    )
    out = benchmark_live(cfg)
    rows = dict(out["quality"])
    assert set(rows) == {"offline gyroflow_default", "offline causal L=3", "live adaptive L=0 zoom 1.25",
                         "live adaptive L=6 zoom 1.25"}  # fmt: skip
    for name, r in rows.items():
        assert r["attenuation_db"] > 3.0, (name, r)  # every path removes shake from a synthetic flight
    assert rows["live adaptive L=6 zoom 1.25"]["crop"] == pytest.approx(0.8)
    # seeing 6 frames ahead smooths at least as well as seeing none
    assert rows["live adaptive L=6 zoom 1.25"]["jitter_deg_s"] <= rows["live adaptive L=0 zoom 1.25"]["jitter_deg_s"]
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

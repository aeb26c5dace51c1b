"""``fwstab benchmark sync`` (the offset error against the truth) and ``fwstab benchmark phases`` (one stabilize
run's phases timed), on a tiny synthetic dataset."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_module

from fwstab.benchmark.phases import benchmark_phases
from fwstab.benchmark.sync import benchmark_sync
from fwstab.errors import InputError


def test_stabilizes_sync_scored_against_the_true_clock(path_cfg, tmp_path):
    res = benchmark_sync(path_cfg("benchmark_sync", [f"out={tmp_path / 's.json'}"]))
    assert res["settings"] == {"mode": "stabilize", "window_s": 10, "pairs": 300} and (tmp_path / "s.json").is_file()
    for r in res["clips"]:  # 1 s clips: one window (here the prepare cache's offset, as stabilize takes it)
        assert r["abs_error_ms"] < 1.5 and abs(r["error_ms"]) <= r["abs_error_ms"] + 1e-9
        assert r["clock"] == "constant" and r["frames"] == 60 and r["sync_cpu_s"] >= 0
    assert res["max_abs_ms"] == max(r["abs_error_ms"] for r in res["clips"])
    with pytest.raises(InputError, match="mode must be"):
        benchmark_sync(path_cfg("benchmark_sync", ["mode=whole"]))


def test_the_first_window_sync_recovers_the_true_offset(path_cfg, tmp_path):
    res = benchmark_sync(path_cfg("benchmark_sync", [f"out={tmp_path / 's.json'}", "mode=first_window"]))
    assert len(res["clips"]) == 2 and (tmp_path / "s.json").is_file()
    for r in res["clips"]:  # offsets drawn in +-200 ms, recovered to a fraction of a millisecond
        assert abs(r["true_offset_ms"]) > 1 and r["abs_error_ms"] < 1.5 and r["confidence"] > 0.9
        assert (r["frames"], r["pair_stride"]) == (60, 1) and r["flow_cpu_s"] > 0
    assert res["max_abs_ms"] == max(r["abs_error_ms"] for r in res["clips"])
    few = benchmark_sync(
        path_cfg("benchmark_sync", ["mode=first_window", "window_s=0.5", "pairs=10", "preset=ultrafast"])
    )
    assert [(r["frames"], r["pair_stride"]) for r in few["clips"]] == [(31, 3), (31, 3)]
    assert few["settings"] == {
        "mode": "first_window",
        "preset": "ultrafast",
        "width": 320,
        "window_s": 0.5,
        "pairs": 10,
    }
    with pytest.raises(InputError, match="preset must be"):
        benchmark_sync(path_cfg("benchmark_sync", ["preset=slow"]))


def test_phases_time_one_stabilize_run_and_restore_the_functions(path_data, tmp_path):
    import fwstab.stabilize.api as api

    before = api.transcode
    clip = sorted((path_data / "clips").iterdir())[0]
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose(
            "benchmark_phases", [f"input={clip}", f"out={tmp_path / 'o.mp4'}", f"report={tmp_path / 'p.json'}"]
        )
    res = benchmark_phases(cfg)
    got = {p["phase"]: p for p in res["phases"]}
    for label in ("load the source", "sync and IMU coverage", "camera path", "zoom (with the zoom limit)",
                  "transcode: decode, warp, encode", "path plot", "path file"):  # fmt: skip
        assert got[label]["calls"] >= 1 and got[label]["wall_s"] >= 0, label
    assert got["transcode: decode, warp, encode"]["calls"] == 1 and "network" not in got
    order = [p["phase"] for p in res["phases"]]
    assert order.index("load the source") < order.index("camera path") < order.index("transcode: decode, warp, encode")
    assert (tmp_path / "o.mp4").stat().st_size > 0 and (tmp_path / "p.json").is_file()
    assert api.transcode is before  # the timers are gone after the run

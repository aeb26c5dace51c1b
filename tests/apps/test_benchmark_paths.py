"""``fwstab benchmark paths``: path-level ground truth of classical specs, checkpoints and one ``method=`` planned
as ``fwstab stabilize`` plans it, on a tiny synthetic dataset."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import yaml

from fwstab.benchmark.pathlevel import input_jitter, select_clips
from fwstab.benchmark.paths import benchmark_paths
from fwstab.errors import InputError


def _mean(res, row, key="attenuation_db"):
    return res["paths"][row]["mean"][key]


def test_none_is_0_db_and_smoothers_attenuate(path_cfg, tmp_path):
    out = tmp_path / "p.json"
    res = benchmark_paths(path_cfg("benchmark_paths", [f"out={out}"]))
    assert list(res["paths"]) == ["none", "gyroflow_default", "plain3d", "lowpass"]
    assert len(res["clips"]) == 2 and res["skipped"] == {}
    for r in res["paths"]["none"]["clips"]:  # virtual = real: the effective camera is the true one
        assert abs(r["attenuation_db"]) < 1e-9 and r["jitter_deg_s"] == pytest.approx(r["input_jitter_deg_s"])
        assert r["frames"] == 60 and r["over"] == 0
    for row in ("gyroflow_default", "plain3d", "lowpass"):
        assert _mean(res, row) > 15, row
        assert 0.8 < _mean(res, row, "crop") < 1.0 and _mean(res, row, "need_max") >= 1.0
    assert json.loads(out.read_text())["paths"]["lowpass"]["mean"] == pytest.approx(res["paths"]["lowpass"]["mean"])


def test_specs_equal_their_method_options(path_cfg):
    res = benchmark_paths(path_cfg("benchmark_paths", ["methods=[plain3d:0.1,lowpass:1.0:3,causal:0.25:0]"]))
    one = benchmark_paths(path_cfg("benchmark_paths", ["method=plain3d", "method.time_constant=0.1", "label=p"]))
    assert _mean(one, "p") == _mean(res, "plain3d:0.1")
    two = benchmark_paths(path_cfg("benchmark_paths", ["method=lowpass", "method.cutoff_hz=1.0", "method.order=3"]))
    assert list(two["paths"]) == ["LowPass"]  # outside a Hydra run the row is named by the method
    assert _mean(two, "LowPass") == _mean(res, "lowpass:1.0:3")
    assert _mean(res, "causal:0.25:0") < _mean(res, "lowpass:1.0:3")  # strictly causal lags: less attenuation
    for bad, msg in (("foo", "Could not find 'method/foo'"), ("plain3d:1:2", "too many values"),
                     ("vidstab", "no camera path"), ("lowpass-pinned:x", "numbers")):  # fmt: skip
        with pytest.raises(InputError, match=msg):
            benchmark_paths(path_cfg("benchmark_paths", [f"methods=[{bad}]"]))


def test_a_zoom_limit_is_held_by_replans_and_the_horizon_lock_levels(path_cfg):
    free = benchmark_paths(path_cfg("benchmark_paths", ["method=gyroflow_default", "label=g"]))["paths"]["g"]
    held = benchmark_paths(
        path_cfg("benchmark_paths", ["method=gyroflow_default", "warp.zoom.max_zoom=1.03", "label=held"])
    )["paths"]["held"]
    assert free["mean"]["zoom_max"] > 1.03
    assert held["mean"]["zoom_max"] <= 1.03 + 1e-9 and held["mean"]["need_max"] <= 1.03 + 1e-9
    assert sum(r["replans"] for r in held["clips"]) > 0
    assert held["mean"]["attenuation_db"] < free["mean"]["attenuation_db"]
    level = benchmark_paths(path_cfg("benchmark_paths", ["method=gyroflow_default", "horizon_lock=1", "label=l"]))
    assert level["paths"]["l"]["mean"]["horizon_deg"] < 0.5 * free["mean"]["horizon_deg"]


def test_sync_truth_ignores_a_wrong_cached_offset(path_data, path_cfg, tmp_path):
    root = tmp_path / "ds"
    shutil.copytree(path_data, root)
    for f in root.glob("cache/prepare-*/*/sync.yaml"):  # the prepare cache's estimate 40 ms off
        s = yaml.safe_load(f.read_text())
        f.write_text(yaml.safe_dump({**s, "offset": float(s["offset"]) + 0.04}))
    rows = ["methods=[gyroflow_default]", f"data={root}"]
    wrong = benchmark_paths(path_cfg("benchmark_paths", rows))
    truth = benchmark_paths(path_cfg("benchmark_paths", [*rows, "sync=truth"]))
    right = benchmark_paths(path_cfg("benchmark_paths", ["methods=[gyroflow_default]"]))  # the fixture's own cache
    assert _mean(truth, "gyroflow_default") > _mean(wrong, "gyroflow_default") + 6
    # the cache's own estimate on these 1 s, 160x90 clips is within a few tenths of a ms of the truth: ~2 dB
    assert _mean(truth, "gyroflow_default") == pytest.approx(_mean(right, "gyroflow_default"), abs=2.5)


def test_clips_calm_filter_and_a_failing_clip(path_data, path_cfg, tmp_path):
    clips = select_clips(path_cfg("benchmark_paths"))
    j = sorted(input_jitter(c) for c in clips)
    calm = benchmark_paths(path_cfg("benchmark_paths", ["methods=[plain3d]", f"max_input_jitter={np.mean(j)}"]))
    assert len(calm["clips"]) == 1 and list(calm["skipped"].values()) == [pytest.approx(j[1])]
    with pytest.raises(InputError, match="max_input_jitter"):
        benchmark_paths(path_cfg("benchmark_paths", [f"max_input_jitter={j[0] / 2}"]))
    # clip folders: the same figures as through the dataset; an IMU that stops early fails that clip only
    bad = shutil.copytree(clips[0].dir, tmp_path / "short-imu")
    lines = (bad / "imu.csv").read_text().splitlines()
    (bad / "imu.csv").write_text("\n".join(lines[: len(lines) // 2]) + "\n")
    folders = f"clips=[{clips[0].dir},{bad}]"
    res = benchmark_paths(path_cfg("benchmark_paths", ["methods=[plain3d]", folders, "sync=truth"]))
    ok, failed = res["paths"]["plain3d"]["clips"]
    same = benchmark_paths(path_cfg("benchmark_paths", ["methods=[plain3d]", "sync=truth"]))["paths"]["plain3d"]
    assert ok["attenuation_db"] == same["clips"][0]["attenuation_db"]
    assert failed["clip"] == "short-imu" and "imu" in failed["error"].lower()
    assert res["paths"]["plain3d"]["mean"]["attenuation_db"] == ok["attenuation_db"]


def test_a_checkpoint_is_planned_as_method_model(path_cfg):
    from fwstab.weights import shipped_checkpoint

    ckpt = f"checkpoints={{full: {shipped_checkpoint()}}}"
    res = benchmark_paths(path_cfg("benchmark_paths", ["methods=[none]", ckpt]))
    full = res["paths"]["full"]
    assert [r["clip"] for r in full["clips"]] == res["clips"] and _mean(res, "full") > 10
    with pytest.raises(InputError, match="not found"):
        benchmark_paths(path_cfg("benchmark_paths", ["checkpoints={x: missing.ckpt}"]))
    from fwstab.benchmark.paths import path_methods

    (name, guard), (_, plain) = path_methods(path_cfg("benchmark_paths", [ckpt, "method=model", "label=m"]))
    assert (name, guard.zoom_guard) == ("full", True) and plain.checkpoint == shipped_checkpoint()
    off = path_methods(path_cfg("benchmark_paths", [ckpt, """checkpoint_overrides=["method.zoom_guard=false"]"""]))
    assert off[0][1].zoom_guard is False
    with pytest.raises(InputError, match="not a method"):
        path_methods(path_cfg("benchmark_paths", [ckpt, """checkpoint_overrides=["zoom_guard=false"]"""]))


def test_without_a_prepare_cache_the_flow_sync_runs_once_per_clip(path_data, path_cfg, tmp_path, monkeypatch):
    import fwstab.stabilize.autosync as autosync

    root = shutil.copytree(path_data, tmp_path / "ds", ignore=shutil.ignore_patterns("cache"))
    calls = []
    real = autosync.flow_band_rotations
    monkeypatch.setattr(autosync, "flow_band_rotations", lambda *a, **k: calls.append(1) or real(*a, **k))
    res = benchmark_paths(path_cfg("benchmark_paths", [f"data={root}", "methods=[none,plain3d,lowpass]"]))
    assert len(calls) == 2  # one estimate per clip, shared by the rows
    truth = benchmark_paths(path_cfg("benchmark_paths", [f"data={root}", "methods=[plain3d]", "sync=truth"]))
    assert _mean(res, "plain3d") == pytest.approx(_mean(truth, "plain3d"), abs=1.5)  # the estimate is close

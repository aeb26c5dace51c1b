"""``fwstab benchmark exact-stability`` (the paper's stability from exact homographies beside SIFT's) and
``fwstab benchmark objective`` (the training losses of candidate paths against the ground truth)."""

from __future__ import annotations

import numpy as np
import pytest
from hydra import compose, initialize_config_module

from _shared import tiny_train_cfg
from fwstab.benchmark.exact_stability import benchmark_exact_stability, exact_homographies, pair_motion
from fwstab.benchmark.objective import benchmark_objective
from fwstab.data.clip import Clip
from fwstab.metrics.scores import stability_score
from fwstab.training.stages import LOSS_NAMES


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_exact_homographies_of_known_rotations(path_data):
    clip = Clip.load(sorted((path_data / "clips").iterdir())[0])
    still, size = exact_homographies(clip, np.repeat(np.eye(3)[None], 30, 0), 320)
    assert size == (320, 180) and all(np.allclose(H, np.eye(3)) for H in still)
    assert stability_score(still).min == 1.0  # no motion: perfectly stable
    roll, _ = exact_homographies(clip, np.stack([_rz(np.radians(0.5) * k) for k in range(30)]), 320)
    for H in roll:  # a roll about the optical axis: an in-plane rotation of the same angle about the centre
        rot, centre = pair_motion(H, size)
        assert abs(rot) == pytest.approx(0.5, abs=1e-9) and np.hypot(*centre) < 0.01


def test_exact_and_sift_stability_of_rendered_paths(path_data, tmp_path):
    from fwstab.apps.stabilize import method_and_options
    from fwstab.stabilize.api import stabilize_source

    clip = sorted((path_data / "clips").iterdir())[1]
    for m in ("none", "gyroflow_default"):
        method, opts = method_and_options([f"method={m}", "path_plot=false"])
        stabilize_source(clip, method, tmp_path / "work" / "videos" / clip.name / f"{m}.mp4", opts)
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        args = [f"work_dir={tmp_path / 'work'}", f"data={path_data}", "features.cache=false"]
        cfg = compose("benchmark_exact_stability", [*args, "methods=[none,gyroflow_default,model-full,intended]"])
    res = benchmark_exact_stability(cfg)
    rows = {r["method"]: r for r in res["rows"]}
    assert set(rows) == {"none", "gyroflow_default", "intended"}  # no model-full video: left out
    assert "sift" not in rows["intended"] and 0 < rows["intended"]["exact"]["stability"] <= 1
    none = rows["none"]["sift"]
    assert none["failed_pairs"] == 0 and none["rot_error_deg"] < 0.5 * none["rot_true_deg"]
    assert rows["gyroflow_default"]["exact"]["stability"] > rows["none"]["exact"]["stability"]


def test_objective_losses_and_tau_picks(path_dataset, tmp_path):
    root, pcfg = path_dataset
    taus = [0.05, 0.25, 1.0]
    cfg = tiny_train_cfg(root, pcfg, tmp_path, [f"out={tmp_path / 'o.json'}", f"taus={taus}"], "benchmark_objective")
    res = benchmark_objective(cfg)
    c = res["candidates"]
    assert list(c) == ["none", "plain3d", "gyroflow_default", "lowpass", "intended"] and res["windows"] > 4
    assert c["none"]["attenuation_db"] == 0.0 and c["intended"]["attenuation_db"] > 100
    assert c["none"]["smoothness"] > 3 * c["plain3d"]["smoothness"]  # the shake is what the smoothness charges
    w = cfg.losses.weights
    for name, got in c.items():  # the mean of the weighted totals is the weighted sum of the mean terms
        assert got["total"] == pytest.approx(sum(w.get(k, 1.0) * got[k] for k in LOSS_NAMES), rel=1e-6), name
    for r in res["taus"].values():  # 50 ms leaves the shake: both the loss and the ground truth say so
        assert r["loss"][0] > r["loss"][1] and r["attenuation_db"][0] < r["attenuation_db"][1] - 3
        assert r["loss_picks"] in taus[1:] and r["truth_picks"] in taus[1:]
    assert (tmp_path / "o.json").is_file()

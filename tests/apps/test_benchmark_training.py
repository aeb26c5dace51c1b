"""``fwstab benchmark training``: iterations/s and the cost / value share of each loss term."""

from __future__ import annotations

import pytest

from _shared import tiny_one_second_dataset, tiny_train_cfg


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return tiny_one_second_dataset(tmp_path_factory, "bt")


def test_benchmark_training_times_every_active_term(tiny, capsys, tmp_path):
    from fwstab.benchmark.training import benchmark_training

    root, pcfg = tiny
    over = ["model.dim=16", "bench.steps=2", "bench.warmup=1", "losses.weights.reconstruction=0"]
    over.append("losses.weights.gt_jitter=1.0")
    cfg = tiny_train_cfg(root, pcfg, tmp_path, over, config="benchmark_training")
    res = benchmark_training(cfg)
    assert res["it_per_s"] > 0
    terms = {k[5:].split(" (")[0] for k in res["ms_per_step"] if k.startswith("loss ")}
    # the last stage's terms, less the zero-weight one, plus the supervised term
    assert terms == {"smoothness", "distortion", "protrusion", "flow_consistency", "gt_jitter"}
    assert abs(sum(res["value_share"].values()) - 1.0) < 1e-9
    assert all(v >= 0 for v in res["ms_per_step"].values())
    assert "it/s" in capsys.readouterr().out

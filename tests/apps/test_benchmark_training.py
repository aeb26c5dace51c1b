"""``python -m fwstab.benchmark_training``: iterations/s and the cost / value share of each loss term."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from _shared import tiny_one_second_dataset


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return tiny_one_second_dataset(tmp_path_factory, "bt")


def test_benchmark_training_times_every_active_term(tiny, capsys):
    from fwstab.benchmark_training import benchmark_training

    root, pcfg = tiny
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose(
            "benchmark_training",
            overrides=[
                f"data={root}",
                "window.length=12",
                "window.stride=6",
                "loader.batch_size=2",
                "model.dim=16",
                "bench.steps=2",
                "bench.warmup=1",
                "losses.weights.reconstruction=0",
                "losses.weights.gt_jitter=1.0",
            ],
        )
    OmegaConf.set_struct(cfg, False)
    cfg.motion = pcfg.motion
    res = benchmark_training(cfg)
    assert res["it_per_s"] > 0
    terms = {k[5:].split(" (")[0] for k in res["ms_per_step"] if k.startswith("loss ")}
    # the last stage's terms, less the zero-weight one, plus the supervised term
    assert terms == {"smoothness", "distortion", "protrusion", "flow_consistency", "gt_jitter"}
    assert abs(sum(res["value_share"].values()) - 1.0) < 1e-9
    assert all(v >= 0 for v in res["ms_per_step"].values())
    assert "it/s" in capsys.readouterr().out

"""Weights-only export (``fwstab.export_weights``) and the shipped default weights of ``method=model``."""

from __future__ import annotations

import importlib.resources

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from _shared import tiny_one_second_dataset, tiny_train_cfg
from fwstab.errors import InputError


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from fwstab.apps.train import train

    base = tmp_path_factory.mktemp("export")
    root, pcfg = tiny_one_second_dataset(tmp_path_factory, "export-ds")
    out = base / "run"
    cfg = tiny_train_cfg(
        root,
        pcfg,
        out,
        [
            "model.dim=16",
            "model.prior=gyroflow",
            "model.bank=[0.1,0.5]",
            "model.inputs.real_path=true",
            "training.stages=[{name: s, steps: 2, lr: 1.0e-2, losses: [smoothness]}]",
        ],
    )
    train(cfg)
    return root, out / "checkpoints" / "last.ckpt"


def test_export_is_weights_only_smaller_and_gives_the_same_corrections(trained, tmp_path):
    from fwstab.apps.export_weights import export_weights
    from fwstab.data.dataset import Dataset
    from fwstab.methods.model import Model

    root, ckpt = trained
    out = tmp_path / "w" / "full.ckpt"
    cfg = OmegaConf.create({"ckpt": str(ckpt), "out": str(out), "provenance": {"command": "make x", "seed": 7}})
    export_weights(cfg)
    assert out.stat().st_size < ckpt.stat().st_size  # no optimizer state
    slim = torch.load(out, map_location="cpu", weights_only=True)
    assert set(slim) == {"state_dict", "hyper_parameters", "provenance"}
    assert all(k.startswith("net.") for k in slim["state_dict"]) and slim["provenance"]["seed"] == 7
    side = OmegaConf.load(out.with_suffix(".yaml"))
    assert side.command == "make x" and side.file == "full.ckpt"
    clip = Dataset.load(root).clip(Dataset.load(root).ids("val")[0])
    a, b = Model(str(ckpt)).corrections(clip), Model(str(out)).corrections(clip)
    np.testing.assert_allclose(a, b, atol=1e-12)
    assert np.abs(1.0 - np.abs(a[:, 0])).max() > 1e-9  # the trained network does correct something


def test_export_refuses_a_foreign_file(tmp_path):
    from fwstab.training.checkpoint import export_weights

    bad = tmp_path / "x.ckpt"
    torch.save({"weights": 1}, bad)
    with pytest.raises(InputError, match="not a fwstab checkpoint"):
        export_weights(bad, tmp_path / "y.ckpt")
    assert not (tmp_path / "y.ckpt").exists()


def test_model_method_without_a_checkpoint_uses_the_shipped_weights(monkeypatch, tmp_path):
    from fwstab import weights
    from fwstab.methods import build_method

    node = OmegaConf.load(importlib.resources.files("fwstab.conf") / "method" / "model.yaml")
    assert node.checkpoint is None
    monkeypatch.setattr(weights, "WEIGHTS_DIR", tmp_path)
    with pytest.raises(InputError, match="no shipped weights here"):
        build_method(node)


def test_path_scores_put_the_model_beside_the_classical_smoothers(trained):
    """What `make run` prints after training: on whole clips, the zeroed network (here its gyroflow prior)
    scores exactly as gyroflow_default, the input attenuates 0 dB, and the model is scored by the same code."""
    from fwstab.apps.final_eval import format_path_scores, path_scores
    from fwstab.data.dataset import Dataset

    root, ckpt = trained
    ids = Dataset.load(root).ids("val")
    s = path_scores(ckpt, root, ids)
    m = {k: v["mean"] for k, v in s.items()}
    assert abs(m["input (no stabilization)"]["attenuation_db"]) < 1e-9
    assert m["gyroflow_default"]["attenuation_db"] > 10.0
    assert m["model (untrained: network zeroed)"] == m["gyroflow_default"]
    assert m["model"]["attenuation_db"] != m["gyroflow_default"]["attenuation_db"]
    text = format_path_scores("val", s)
    assert "gyroflow_default" in text and "model (untrained" in text and len(text.splitlines()) == 2 + len(s)


def test_the_shipped_weights_are_small_weights_only_and_the_default_model():
    from fwstab.methods import build_method
    from fwstab.weights import shipped_checkpoint

    path = shipped_checkpoint()
    assert path.stat().st_size < 8e6
    slim = torch.load(path, map_location="cpu", weights_only=True)
    assert set(slim) == {"state_dict", "hyper_parameters", "provenance"}
    assert slim["provenance"]["command"] == "make train-full"
    side = OmegaConf.load(path.with_suffix(".yaml"))
    assert side.run.default_data.splits.train == 32 and side.run.steps_scale == 0.3 and side.commit
    node = OmegaConf.load(importlib.resources.files("fwstab.conf") / "method" / "model.yaml")
    m = build_method(node)
    assert m.checkpoint == path and m.net.prior == "lowpass" and m.net.bank == 4

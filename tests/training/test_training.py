"""Learning stack: configs compose, the untrained network is the identity, stages switch, a tiny run's loss
falls, checkpoints load safely, resume reproduces the uninterrupted run."""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import pytest
import torch
import yaml
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from _shared import tb_dir, tiny_prepared_dataset, tiny_train_cfg
from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_angle_between, quat_exp
from fwstab.training.checkpoint import build_network, load_network, read_checkpoint
from fwstab.training.stages import EpochStartCheckpoint, Stage, StageSchedule

torch.set_num_threads(1)
ABLATIONS = ["fc_head", "concat_fusion", "no_fg_removal", "single_stage"]
CONF = importlib.resources.files("fwstab.conf")


def _compose(overrides=()):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        return compose("train", overrides=list(overrides))


def _options(group):
    return sorted(p.name[:-5] for p in (CONF / group).iterdir() if p.name.endswith(".yaml"))


@pytest.mark.parametrize("ablation", [None, *ABLATIONS, "variant=paper", "variant=online"])
def test_every_ablation_composes_and_builds(ablation):
    over = [] if ablation is None else [f"+{ablation}" if "=" in ablation else f"+ablation={ablation}"]
    cfg = _compose(over)
    assert cfg.ablation == (ablation or "full").replace("variant=", "")
    net = build_network(OmegaConf.to_container(cfg.model, resolve=True))
    B, T = 2, 5
    r = quat_exp(0.05 * torch.randn(B, T, 3))
    p = quat_exp(0.02 * torch.randn(B, T, 3))
    bank = p[:, :, None].expand(B, T, len(cfg.model.bank), 4)
    delta = net(torch.randn(B, T, 2, 32, 56), torch.randn(B, T, 16, 6), r=r, prior=p, bank=bank)
    assert delta.shape == (B, T, 4)
    # untrained: no correction of the base path (the prior, or the real camera for the paper's model)
    assert quat_angle_between(delta, torch.tensor([1.0, 0, 0, 0])).max() < 1e-6
    assert net.prior == (
        "none" if ablation == "variant=paper" else "causal" if ablation == "variant=online" else "lowpass"
    )
    if ablation == "single_stage":
        assert len(cfg.training.stages) == 1
    if ablation == "no_fg_removal":
        assert cfg.window.use_clean_flow is False


@pytest.mark.parametrize("group", ["model/fusion", "model/head", "trainer", "training/stages", "model/flow_encoder"])
def test_every_option_composes(group):
    for opt in _options(group):
        cfg = _compose([f"{group}={opt}"])
        assert cfg is not None


def test_stage_schedule_boundaries():
    s = StageSchedule(
        [Stage("a", 200, 1e-3, ("smoothness",)), Stage("b", 300, 5e-4, ("smoothness", "distortion"), 1.0)]
    )
    assert s.total_steps == 500
    assert [s.index_at(k) for k in (0, 199, 200, 499, 600)] == [0, 0, 1, 1, 1]
    with pytest.raises(ValueError, match="unknown loss"):
        Stage("c", 10, 1e-3, ("smoothnes",))


def test_steps_scale_shrinks_every_stage():
    from fwstab.apps.train import schedule_from
    from fwstab.errors import InputError

    s = schedule_from(_compose(["steps_scale=0.05"]))
    assert [st.steps for st in s.stages] == [10, 15, 25] and s.total_steps == 50
    assert schedule_from(_compose([])).total_steps == 300  # the default: the paper's shape at 0.3
    assert schedule_from(_compose(["steps_scale=1.0"])).total_steps == 1000
    assert [st.steps for st in schedule_from(_compose(["steps_scale=0.001"])).stages] == [1, 1, 1]
    with pytest.raises(InputError, match="steps_scale"):
        schedule_from(_compose(["steps_scale=0"]))


# --------------------------------------------------------------------------------------- tiny training
@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("train") / "ds"
    return tiny_prepared_dataset(
        root,
        ["splits.train=3", "splits.val=1", "splits.test=1", "synth.video.duration_s=1.2", "synth/foreground=objects"],
    )


def _short_stages(n=(4, 4, 4)):
    return [
        f"training.stages=[{{name: s, steps: {n[0]}, lr: 1.0e-3, losses: [smoothness]}},"
        f"{{name: b, steps: {n[1]}, lr: 5.0e-4, grad_clip: 1.0, losses: [smoothness, distortion, protrusion]}},"
        f"{{name: f, steps: {n[2]}, lr: 1.0e-4, grad_clip: 1.0, losses: [smoothness, distortion, protrusion, "
        f"flow_consistency, reconstruction]}}]"
    ]


@pytest.mark.parametrize("ablation", [None, *ABLATIONS])
def test_each_ablation_trains_a_few_steps(tiny_data, tmp_path, ablation):
    from fwstab.apps.train import train

    root, pcfg = tiny_data
    extra = [] if ablation is None else [f"+ablation={ablation}"]
    stages = (
        _short_stages((2, 2, 2))
        if ablation != "single_stage"
        else [
            "training.stages=[{name: all, steps: 6, lr: 1.0e-3, grad_clip: 1.0, losses: [smoothness, distortion, "
            "protrusion, flow_consistency, reconstruction]}]"
        ]
    )
    metrics = train(tiny_train_cfg(root, pcfg, tmp_path, [*extra, *stages]))
    val = metrics["val"]
    assert all(torch.isfinite(torch.tensor(v)) for v in val.values())
    assert "val/jitter_deg_s" in val and "val/flow_consistency" in val
    assert (tmp_path / "checkpoints" / "last.ckpt").exists()
    assert list(tb_dir(tmp_path).glob("events.out.tfevents.*"))


def test_tiny_run_loss_falls_and_checkpoint_loads(tiny_data, tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from fwstab.apps.train import train

    root, pcfg = tiny_data
    stages = "training.stages=[{name: s, steps: 60, lr: 3.0e-3, losses: [smoothness]}]"
    cfg = tiny_train_cfg(root, pcfg, tmp_path, ["+variant=paper", stages, "final_eval=true"])
    metrics = train(cfg)
    # the final evaluation stabilized the val clip at full resolution and scored it
    fe = metrics["final_eval"]["mean"]
    assert 0 < fe["stability"] <= 1 and 0 < fe["distortion"] <= 1 and 0 < fe["cropping"] <= 1
    assert fe["attenuation_db"] > 0
    ea = EventAccumulator(str(tb_dir(tmp_path)))
    ea.Reload()
    losses = [e.value for e in ea.Scalars("train/smoothness")]
    assert len(losses) >= 50
    first, last = sum(losses[:10]) / 10, sum(losses[-10:]) / 10
    assert last < 0.6 * first, (first, last)
    tags = ea.Tags()
    assert "final/stability" in tags["scalars"] and "final/cropping" in tags["scalars"]
    assert "val/trajectory" in tags["images"] and "val/input_vs_stabilized" in tags["images"]
    # checkpoint: weights_only-safe, rebuilds the architecture from the stored config
    ck = tmp_path / "checkpoints" / "last.ckpt"
    assert torch.load(ck, weights_only=True, map_location="cpu")["hyper_parameters"]["model"]["dim"] == 32
    net, stored = load_network(ck)
    assert stored["window"]["length"] == 12
    out = net(torch.zeros(1, 3, 2, 32, 56), torch.zeros(1, 3, 16, 6))
    assert out.shape == (1, 3, 4)
    bad = tmp_path / "bad.ckpt"
    bad.write_bytes(ck.read_bytes()[:1000])
    with pytest.raises(InputError, match="corrupt or unreadable checkpoint"):
        read_checkpoint(bad)
    with pytest.raises(InputError, match="not found"):
        read_checkpoint(tmp_path / "none.ckpt")


def test_resume_reproduces_the_uninterrupted_run(tiny_data, tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from fwstab.apps.train import train

    root, pcfg = tiny_data
    stages = _short_stages((10, 10, 15))  # 15 steps per epoch: the resumed run covers steps 15..34

    def curve(d):
        ea = EventAccumulator(str(tb_dir(d)))
        ea.Reload()
        return {e.step: e.value for e in ea.Scalars("train/loss")}

    full = tmp_path / "full"
    train(tiny_train_cfg(root, pcfg, full, stages))
    # checkpoints at the starts of epochs 1 and 2 (steps 15, 30) and last.ckpt; nothing temporary left
    names = sorted(p.name for p in (full / "checkpoints").iterdir())
    assert names == ["epoch0001-step000015.ckpt", "epoch0002-step000030.ckpt", "last.ckpt"]
    assert read_checkpoint(full / "checkpoints" / "last.ckpt")["global_step"] == 35
    # the same run stopped after one epoch (as if killed there), then resumed from its last checkpoint
    part = tmp_path / "part"
    train(tiny_train_cfg(root, pcfg, part, [*stages, "+trainer.max_epochs=1"]))
    ck = part / "checkpoints" / "last.ckpt"
    resumed = tmp_path / "resumed"
    train(tiny_train_cfg(root, pcfg, resumed, [*stages, f"ckpt_path='{ck}'"]))
    a, b = curve(full), curve(resumed)
    common = sorted(set(a) & set(b))
    assert len(common) >= 15
    for k in common:
        assert a[k] == pytest.approx(b[k], rel=1e-5, abs=1e-7), k
    assert yaml.safe_load((resumed / "metrics.yaml").read_text())["val"]


@pytest.mark.slow
def test_ddp_cpu_with_two_processes(tiny_data, tmp_path):
    import subprocess
    import sys

    root, _ = tiny_data
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "fwstab.train",
            f"data={root}",
            "trainer=ddp_cpu",
            "window.length=12",
            "window.stride=6",
            "loader.batch_size=2",
            "model.dim=32",
            "test_after_fit=false",
            "final_eval=false",
            "motion/flow=farneback",
            "motion.prepare.store_size=[32,56]",
            "motion.prepare.frames_size=[32,56]",
            "motion.prepare.working_width=160",
            f"hydra.run.dir={tmp_path}",
            "training.stages=[{name: s, steps: 6, lr: 1.0e-3, losses: [smoothness, distortion]}]",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert "val:" in r.stdout and (tmp_path / "checkpoints" / "last.ckpt").exists()


@pytest.mark.slow
def test_full_default_run(tmp_path):
    """The README's main job (``make run``): embedded default data synthesized and prepared, the paper's 3-stage
    schedule at steps_scale 0.3 (300 iterations; minutes). The network improves on its own start (the zero-phase
    low-pass prior): validation jitter over the windows below 0.95x the untrained model's (0.89x measured),
    and on whole validation clips it attenuates more than gyroflow_default (34.9 vs 33.0 dB)."""
    import subprocess
    import sys
    import time

    t0 = time.time()
    r = subprocess.run(
        [sys.executable, "-m", "fwstab.train", f"hydra.run.dir={tmp_path / 'run'}"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=1800,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    m = yaml.safe_load((tmp_path / "run" / "metrics.yaml").read_text())
    assert m["val"]["val/jitter_deg_s"] < 0.95 * m["val_untrained"]["val/jitter_deg_s"]
    clips = m["clip_scores_val"]
    assert clips["model"]["mean"]["attenuation_db"] > clips["gyroflow_default"]["mean"]["attenuation_db"]
    print(f"full default run: {time.time() - t0:.0f} s", m["val"])


def test_embedded_default_data_is_synthesized_and_prepared(tmp_path):
    from fwstab.apps.train import ensure_dataset
    from fwstab.data import Dataset

    cfg = _compose(
        [
            f"default_data.out={tmp_path / 'ds'}",
            "default_data.splits={train: 1, val: 1, test: 0}",
            "synth.video.width=96",
            "synth.video.height=54",
            "synth.video.duration_s=0.4",
            "motion/flow=farneback",
            "motion.prepare.working_width=96",
        ]
    )
    root, cache = ensure_dataset(cfg)
    assert Dataset.load(root).ids() == ["train-000-architecture", "val-000-architecture"]
    assert (cache / "val-000-architecture" / "source.yaml").exists()
    # a second call reuses both (nothing is regenerated)
    mtime = (root / "dataset.yaml").stat().st_mtime_ns
    assert ensure_dataset(cfg)[1] == cache and (root / "dataset.yaml").stat().st_mtime_ns == mtime


class _FakeTrainer:
    """What EpochStartCheckpoint uses of a Trainer; a checkpoint file holds its step."""

    is_global_zero = True

    def __init__(self) -> None:
        self.current_epoch = 0
        self.global_step = 0

    def save_checkpoint(self, path, weights_only=False) -> None:
        Path(path).write_text(str(self.global_step))


@pytest.mark.parametrize(("keep", "kept"), [(2, [40, 50]), (0, []), (None, [10, 20, 30, 40, 50])])
def test_checkpoint_retention_keeps_the_newest_and_last_is_current(tmp_path, keep, kept):
    cb = EpochStartCheckpoint(tmp_path, keep=keep)
    tr = _FakeTrainer()
    for epoch in range(6):  # epochs 0..5 of 10 steps; the start of epoch 0 saves nothing
        tr.current_epoch, tr.global_step = epoch, 10 * epoch
        cb.on_train_epoch_start(tr, None)
        assert epoch == 0 or (tmp_path / "last.ckpt").read_text() == str(10 * epoch)  # always the current state
    tr.global_step = 55
    cb.on_train_end(tr, None)
    assert [int(p.read_text()) for p in cb.epoch_files()] == kept
    assert (tmp_path / "last.ckpt").read_text() == "55"
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith("epoch")) == ["last.ckpt"]


def test_tiny_run_of_the_default_model_lowers_the_ground_truth_jitter(tiny_data, tmp_path):
    """The default (offline) model starts at its lowpass prior; over every training window, the supervised
    term it trains on is lower after a short run than at that start."""
    import torch.utils.data as tud

    from fwstab.apps.train import build_module, train
    from fwstab.training.checkpoint import load_network

    root, pcfg = tiny_data
    stages = "training.stages=[{name: s, steps: 60, lr: 3.0e-3, losses: [smoothness]}]"
    # 12-frame windows: output smoothing of 1 frame (the default 6 would average most of such a window)
    cfg = tiny_train_cfg(root, pcfg, tmp_path, [stages, "model.head.smooth_sigma=1.0"])
    metrics = train(cfg)
    _, dm, module = build_module(cfg)  # zero-initialised head: the prior

    def mean_gt_jitter() -> float:
        loader = tud.DataLoader(dm.dataset("train"), batch_size=4, shuffle=False)
        with torch.no_grad():
            vals = [float(module.compute_losses(b, module(b), ("gt_jitter",))["gt_jitter"]) for b in loader]
        return sum(vals) / len(vals)

    start = mean_gt_jitter()
    module.net.load_state_dict(load_network(tmp_path / "checkpoints" / "last.ckpt")[0].state_dict())
    trained = mean_gt_jitter()
    assert trained < 0.9 * start, (start, trained)
    assert metrics["val_untrained"]["val/attenuation_db"] > 10.0  # the prior alone already stabilizes


def test_gt_jitter_log_form_is_the_log_of_each_windows_mse(tiny_data, tmp_path):
    """``losses.gt_jitter_form=log``: the supervised term is the mean over windows of log(mse + eps), so a
    calm window counts by its ratio (as the dB metric), not by its share of the squared rate."""
    import torch.utils.data as tud

    from fwstab.apps.train import build_module

    root, pcfg = tiny_data
    _, dm, m_mse = build_module(tiny_train_cfg(root, pcfg, tmp_path / "a", []))
    _, _, m_log = build_module(tiny_train_cfg(root, pcfg, tmp_path / "b", ["losses.gt_jitter_form=log"]))
    b = next(iter(tud.DataLoader(dm.dataset("train"), batch_size=1, shuffle=False)))
    with torch.no_grad():
        v = m_mse(b)
        mse = float(m_mse.compute_losses(b, v, ("gt_jitter",))["gt_jitter"])
        log = float(m_log.compute_losses(b, v, ("gt_jitter",))["gt_jitter"])
    eps = m_log.loss_cfg.gt_jitter_eps
    assert log == pytest.approx(float(torch.log(torch.tensor(mse + eps))), rel=1e-6, abs=1e-9)
    with pytest.raises(ValueError, match="gt_jitter_form"):
        _, _, m_bad = build_module(tiny_train_cfg(root, pcfg, tmp_path / "c", ["losses.gt_jitter_form=bad"]))
        m_bad.compute_losses(b, v, ("gt_jitter",))

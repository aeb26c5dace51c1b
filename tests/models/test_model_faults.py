"""The model under sensor faults: the repaired-span input, the real camera's correction (unsmoothed, bounded,
supervised by ``gt_real``), ``method.residual`` (0 = the prior alone), training on repaired faulted clips, and
the ``truth:<spec>`` row of the path-level benchmark."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from _shared import tiny_prepared_dataset, tiny_train_cfg
from fwstab.geometry.quaternion import quat_angle_between, quat_conj, quat_exp, quat_mul
from fwstab.models.heads import _ToQuat
from fwstab.training.checkpoint import build_network
from fwstab.training.windows import interval_coverage

torch.set_num_threads(1)


def _net(overrides=(), dim=32):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose("train", overrides=[f"model.dim={dim}", *overrides])
    return build_network(OmegaConf.to_container(cfg.model, resolve=True))


def test_interval_coverage_is_the_fraction_of_each_interval_inside_the_spans():
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    got = interval_coverage(t, [(0.5, 1.25), (1.0, 1.5), (3.9, 9.0)])  # the first two overlap: counted once
    assert np.allclose(got, [0.5, 0.5, 0.0, 0.1])
    assert np.allclose(interval_coverage(t, []), 0.0)
    assert interval_coverage(t[:1], [(0.0, 1.0)]).shape == (0,)


@torch.no_grad()
def test_raw_outputs_are_not_smoothed_and_are_bounded():
    torch.manual_seed(0)
    out = _ToQuat(8, extra=2, smooth_sigma=4.0, raw=3, raw_max=0.02)
    torch.nn.init.normal_(out.lin.weight, std=1.0)
    x = torch.zeros(1, 21, 8)
    y0 = out(x)
    assert y0.shape == (1, 21, 4 + 2 + 3)
    x[0, 10] = 3.0  # an impulse at one step
    d = (out(x) - y0).abs().sum(-1)[0]
    raw = (out(x) - y0)[0, :, 6:].abs().sum(-1)
    assert raw[10] > 1e-3 and float(raw[:10].sum() + raw[11:].sum()) == 0.0  # the raw channels: that step only
    assert float(d[7]) > 1e-4  # the smoothed ones spread to the neighbours
    x[0, 10] = 1e4
    assert float(out(x)[..., 6:].abs().max()) <= 0.02 + 1e-7


@torch.no_grad()
def test_correction_starts_at_the_identity_and_the_repaired_input_is_read():
    torch.manual_seed(0)
    net = _net(["model.correction=true", "model.inputs.repaired=true", "model.correction_max_deg=2.0"])
    assert net.correction and net.repaired_input and abs(net.head.out.raw_max - np.radians(2.0)) < 1e-9
    B, T = 2, 6
    flow, imu = torch.randn(B, T, 2, 32, 56), torch.randn(B, T, 16, 6)
    r = quat_exp(0.05 * torch.randn(B, T, 3))
    p = quat_exp(0.05 * torch.randn(B, T, 3))
    bank = quat_exp(0.05 * torch.randn(B, T, 4, 3))
    d, c = net.outputs(flow, imu, r, p, bank)
    assert torch.allclose(c, torch.tensor([1.0, 0, 0, 0]).expand_as(c))
    assert torch.allclose(net(flow, imu, r, p, bank), d)
    torch.nn.init.normal_(net.head.out.lin.weight, std=0.5)
    vis = _net(["model.inputs.vision=true"])
    assert vis.head.lstm.input_size == net.head.lstm.input_size - 2 + 4  # 4 vision channels, no repaired ones
    rep = torch.zeros(B, T, 2)
    _, c0 = net.outputs(flow, imu, r, p, bank, rep)
    _, c1 = net.outputs(flow, imu, r, p, bank, rep + 1.0)
    assert float(quat_angle_between(c0, c1).max()) > 1e-4
    angle = quat_angle_between(c0, torch.tensor([1.0, 0, 0, 0]))
    assert 0.0 < float(angle.max()) <= np.sqrt(3.0) * np.radians(2.0) * 1.0001  # each axis bounded


def _gt_real_case():
    from fwstab.training.module import LossConfig, StabModule

    net = _net(["model.correction=true"])
    module = StabModule(net, None, None, LossConfig(weights={"smoothness": 1.0, "gt_real": 1.0}))
    B, T = 2, 8
    torch.manual_seed(1)
    q_true = quat_exp(0.1 * torch.randn(B, T + 1, 3))
    e = 0.01 * torch.randn(B, T + 1, 3)
    err = quat_exp(e - e[:, :T].mean(1, keepdim=True))  # the gyro path's error (body frame, r = q_true ⊗ err), its
    # window mean zero: the exact correction then carries no constant either
    r = quat_mul(q_true, err)
    batch = {"q_true": q_true, "r": r, "q_rows": r[:, :, None], "q_target": r, "has_gt": torch.ones(B)}
    batch["fps"] = torch.full((B,), 60.0)
    return module, batch, err, T


def test_gt_real_is_zero_for_the_exact_correction_and_refused_without_one():
    from fwstab.training.module import LossConfig, StabModule

    module, batch, err, T = _gt_real_case()
    v = batch["r"][:, :T]
    exact = module.compute_losses(batch, v, ("gt_real",), quat_conj(err[:, :T]))["gt_real"]
    ident = torch.zeros(2, T, 4)
    ident[..., 0] = 1.0
    none = module.compute_losses(batch, v, ("gt_real",), ident)["gt_real"]
    assert float(exact) < 1e-8 and float(none) > 0.1  # (rad/s)^2: 0.01 rad of frame-to-frame error at 60 fps
    still = {**batch, "q_true": ident.repeat(1, 2, 1)[:, : T + 1], "r": ident.repeat(1, 2, 1)[:, : T + 1]}
    k = quat_exp(torch.tensor([0.01, 0.0, 0.0])).expand(2, T, 4)  # a constant correction of a still camera
    anchored = module.compute_losses(still, v, ("gt_real",), k)["gt_real"]
    assert abs(float(anchored) - (0.01 * 60.0 / T) ** 2) < 1e-3 * (0.01 * 60.0 / T) ** 2  # costs (0.01 fps / T)^2
    with pytest.raises(ValueError, match=r"model\.correction"):
        StabModule(_net(), None, None, LossConfig(weights={"gt_real": 1.0}))


def test_corrected_target_shows_the_intended_path_from_the_corrected_camera():
    module, batch, _, T = _gt_real_case()
    c = quat_exp(0.02 * torch.randn(2, T, 3))
    target = module.corrected_target(batch, c, T)
    # warping from r ⊗ c to the corrected target shows what warping from r to q_target shows
    r = batch["r"][:, :T]
    a = quat_mul(quat_conj(quat_mul(r, c)), target)
    b = quat_mul(quat_conj(r), batch["q_target"][:, :T])
    assert float(quat_angle_between(a, b).max()) < 1e-5
    assert torch.equal(module.corrected_target(batch, None, T), batch["q_target"][:, :T])


@pytest.fixture(scope="module")
def faulted(tmp_path_factory):
    """One 2 s train clip with gyro dropouts and one clean val clip (160x90), prepared."""
    root = tmp_path_factory.mktemp("faulted") / "ds"
    return tiny_prepared_dataset(
        root,
        ["splits.train=1", "splits.val=1", "splits.test=0", "synth.video.duration_s=2.0", "synth/faults=dropouts"],
    )


def test_training_repairs_the_faulted_clips_and_the_model_method_reads_them(faulted, tmp_path):
    """``loader.repair``: the windows integrate the repaired gyro and carry its spans; a trained correction
    network's plan warps from the corrected real camera; ``residual=0`` is the prior alone."""
    from fwstab.apps.train import build_module, train
    from fwstab.benchmark.pathlevel import clip_source, path_options, plan_clip
    from fwstab.geometry.rotations import qangle_between, qconj, qmul
    from fwstab.methods.model import Model

    root, pcfg = faulted
    over = ["model.correction=true", "model.inputs.repaired=true", "losses.weights.gt_real=10.0"]
    stages = "training.stages=[{name: s, steps: 2, lr: 0.01, losses: [smoothness]}]"
    cfg = tiny_train_cfg(root, pcfg, tmp_path, [*over, stages])
    raw = tiny_train_cfg(root, pcfg, tmp_path / "raw", over)
    cfg.loader.repair = True
    _, dm, _ = build_module(cfg)
    _, dm_raw, _ = build_module(raw)
    train_cw, raw_cw = dm.dataset("train").clips[0], dm_raw.dataset("train").clips[0]
    assert train_cw.repaired[:, 0].max() > 0.5 and raw_cw.repaired.max() == 0.0
    assert qangle_between(train_cw.q_rows, raw_cw.q_rows).max() > 1e-3  # the repaired log, not the raw one
    val = dm.dataset("val").clips[0].repaired  # this clip's four dropouts: the repair vouches for some, not all
    assert val[:, 1].max() > 0.5 and val[:, 0].max() > 0.5
    w = dm.dataset("train")[0]
    assert w["repaired"].shape == (12, 2) and w["q_true"].shape == (13, 4) and w["vision"].shape == (12, 4)
    # vision: the flow's rotation of a pair minus the gyro's between the same rows (a rate); measured pairs flagged
    vis = train_cw.vision
    assert set(np.unique(vis[:, 3])) <= {0.0, 1.0} and vis[:, 3].sum() > 0.9 * len(vis)
    rv = train_cw.prep.rotations()["rotvec"]
    ok = vis[:, 3] > 0
    assert np.abs(vis[ok, :3] / train_cw.fps).max() < 0.5 * np.abs(rv[ok]).max() + 0.02  # a residual, not the motion
    train(cfg)
    ckpt = str(tmp_path / "checkpoints" / "last.ckpt")
    opts = path_options(OmegaConf.create({"sync": "prepared", "warp": {"rows": 5}}))
    clip = dm.ds.clip(dm.ds.ids("train")[0])
    src = clip_source(clip, "prepared")
    model = Model(ckpt)
    with torch.no_grad():
        torch.nn.init.normal_(model.net.head.out.lin.weight, std=0.3)
    planned = plan_clip(src, model, opts)
    ctx, plan = planned.ctx, planned.fit.plan
    assert ctx.source.repaired_spans  # stabilize repaired the log before the model planned
    real = ctx.real_path()
    c = qmul(qconj(real.q_mid), plan.plot_real)
    assert qangle_between(c, np.array([1.0, 0, 0, 0])).max() > 1e-4  # the warp maps from r ⊗ c
    rows_c = qmul(qconj(real.q_rows), plan.q_rows)
    assert qangle_between(rows_c, np.broadcast_to(c[:, None], rows_c.shape)).max() < 1e-9  # every row alike
    prior = Model(ckpt, residual=0.0)
    with torch.no_grad():
        torch.nn.init.normal_(prior.net.head.out.lin.weight, std=0.3)
    p = prior.plan(ctx)
    assert qangle_between(p.q_rows, real.q_rows).max() < 1e-9  # no correction
    assert qangle_between(p.q_virtual, p.q_fallback).max() < 1e-6  # the prior path itself


def test_truth_row_plans_on_the_true_camera(faulted):
    from fwstab.benchmark.pathlevel import clip_source, path_options, plan_clip, plan_scores, spec_method
    from fwstab.data.dataset import Dataset
    from fwstab.errors import InputError

    root, _ = faulted
    clip = Dataset.load(root).clip("train-000-architecture")
    opts = path_options(OmegaConf.create({"sync": "prepared", "warp": {"rows": 5}}))
    src = clip_source(clip, "prepared")
    truth = plan_clip(src, spec_method("truth:lowpass"), opts)
    q_true = clip.gt().true_track().at(truth.fit.plan.t)
    from fwstab.geometry.rotations import qangle_between

    assert qangle_between(truth.fit.plan.plot_real, q_true).max() < 1e-9
    on_log = plan_scores(clip, plan_clip(src, spec_method("lowpass"), opts))
    assert plan_scores(clip, truth)["attenuation_db"] > on_log["attenuation_db"] + 1.0  # the dropouts cost it
    assert spec_method("truth:plain3d:0.1").inner.smoother.time_constant == 0.1
    with pytest.raises(InputError, match="classical"):
        spec_method("truth:model")


def test_extra_data_synthesizes_faulted_clips_that_join_the_training_split(faulted, tmp_path):
    from fwstab.apps.train import build_module
    from fwstab.errors import InputError

    root, pcfg = faulted
    extra = tmp_path / "extra"
    spec = f"{{out: {extra}, name: extra, seed: 5, splits: {{train: 1}}, faults: saturation}}"
    small = ["synth.video.width=160", "synth.video.height=90", "synth.video.duration_s=1.0"]
    cfg = tiny_train_cfg(root, pcfg, tmp_path / "run", [f"extra_data=[{spec}]", *small])
    _, dm, _ = build_module(cfg)
    train = dm.dataset("train")
    assert [c.clip.dir.parent.parent for c in train.clips] == [root, extra]
    assert "family: saturation" in (extra / "clips" / "train-000-architecture" / "gt" / "faults.yaml").read_text()
    assert len(train) == sum(len(c.starts) for c in train.clips)
    bad = tiny_train_cfg(root, pcfg, tmp_path / "bad", ["extra_data=[{out: x, faults: lava}]"])
    with pytest.raises(InputError, match="unknown faults 'lava'"):
        build_module(bad)
    bad = tiny_train_cfg(root, pcfg, tmp_path / "bad", ["extra_data=[{out: x, faults: dropouts, faults_off: [clock]}]"])
    with pytest.raises(InputError, match="faults_off names 'clock'"):
        build_module(bad)


def test_the_robustness_benchmarks_prior_row_plans_the_checkpoints_prior_not_its_network(faulted):
    """``prior: true`` rows (:class:`fwstab.benchmark.robustness.ModelPrior`): the plan is the checkpoint's prior
    path, as ``method.residual=0``, not the network's."""
    from fwstab.benchmark.pathlevel import clip_source, path_options, plan_clip
    from fwstab.benchmark.robustness import ModelPrior
    from fwstab.data.dataset import Dataset
    from fwstab.geometry.rotations import qangle_between
    from fwstab.methods.model import Model

    root, _ = faulted
    src = clip_source(Dataset.load(root).clip("train-000-architecture"), "prepared")
    opts = path_options(OmegaConf.create({"sync": "prepared", "warp": {"rows": 5}}))
    ckpt = "src/fwstab/weights/full.ckpt"
    planned = plan_clip(src, Model(ckpt), opts)
    net = planned.fit.plan
    prior, zeroed = (plan_clip(src, m, opts).fit.plan for m in (ModelPrior(ckpt), Model(ckpt, residual=0.0)))
    moved = np.degrees(qangle_between(net.q_virtual, prior.q_virtual).max())
    assert moved > 0.05, moved  # the network moves the path off its prior
    assert qangle_between(prior.q_virtual, zeroed.q_virtual).max() < 1e-9
    p = ModelPrior(ckpt).plan(planned.ctx)
    assert qangle_between(p.q_virtual, p.q_fallback).max() < 1e-6  # the prior path itself

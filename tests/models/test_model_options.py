"""The model's options: the head's look-ahead, the real path as an input, a classical prior to predict a
residual on (the prior alone = the network zeroed reproduces the classical smoother), window length at
inference."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from _shared import tiny_one_second_dataset, tiny_train_cfg
from fwstab.geometry.quaternion import quat_angle_between, quat_exp, quat_mul
from fwstab.models.heads import LstmHead
from fwstab.training.checkpoint import build_network

torch.set_num_threads(1)


def _compose(overrides=()):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        return compose("train", overrides=list(overrides))


def _net(overrides=(), dim=32):
    cfg = _compose(["+variant=paper", f"model.dim={dim}", *overrides])  # the paper's model + the options
    return build_network(OmegaConf.to_container(cfg.model, resolve=True)), cfg


def _randomise_out(head):
    torch.nn.init.normal_(head.out.lin.weight, std=0.5)


def test_the_paper_variant_is_the_papers_model_and_the_default_is_the_offline_one():
    net, cfg = _net()
    assert net.prior == "none" and net.real_path is False and net.head.lookahead == 0 and net.bank == 0
    assert cfg.window.prior == "none" and cfg.losses.weights.gt_jitter == 0 and not net.head.lstm.bidirectional
    assert net.head.lstm.input_size == net.fusion.out_dim
    d = _compose(["model.dim=32"])
    net = build_network(OmegaConf.to_container(d.model, resolve=True))
    assert net.prior == "lowpass" and net.bank == 4 and net.real_path and net.head.lstm.bidirectional
    assert net.head.out.smooth_sigma == 6.0 and d.losses.weights.gt_jitter == 30.0 and d.window.prior == "lowpass"


@pytest.mark.parametrize("mode", ["delay", "stack"])
@pytest.mark.parametrize("L", [0, 1, 3])
def test_lookahead_sees_exactly_L_frames_ahead(L, mode):
    torch.manual_seed(0)
    head = LstmHead(8, hidden=16, layers=1, lookahead=L, lookahead_mode=mode)
    _randomise_out(head)
    x = torch.randn(1, 10, 8)
    y = head(x)
    assert y.shape == (1, 10, 4)
    t = 4
    x2 = x.clone()
    x2[:, t + L + 1 :] += 5.0  # beyond the look-ahead: the correction of frame t must not change
    assert torch.allclose(head(x2)[:, : t + 1], y[:, : t + 1], atol=1e-6)
    x3 = x.clone()
    x3[:, t + L] += 5.0  # the last input frame t may see
    assert not torch.allclose(head(x3)[:, t], y[:, t], atol=1e-6)


def test_lookahead_with_bidirectional_is_refused():
    with pytest.raises(ValueError, match="causal"):
        LstmHead(8, bidirectional=True, lookahead=2)
    with pytest.raises(ValueError, match="lookahead_mode"):
        LstmHead(8, lookahead=2, lookahead_mode="peek")


def test_real_path_input_shapes_and_use():
    torch.manual_seed(0)
    net, _ = _net(["model.inputs.real_path=true", "model.prior=plain3d"])
    assert net.head.lstm.input_size == net.fusion.out_dim + 6
    _randomise_out(net.head)
    B, T = 2, 5
    flow, imu = torch.randn(B, T, 2, 32, 56), torch.randn(B, T, 16, 6)
    r = quat_exp(0.05 * torch.randn(B, T, 3))
    p = quat_exp(0.05 * torch.randn(B, T, 3))
    d1 = net(flow, imu, r=r, prior=p)
    assert d1.shape == (B, T, 4)
    r2 = quat_exp(0.05 * torch.randn(B, T, 3))
    assert not torch.allclose(d1, net(flow, imu, r=r2, prior=p))  # the path reaches the head
    with pytest.raises(ValueError, match="real_path"):
        net(flow, imu)


def test_prior_alone_is_the_prior():
    """Untrained (zero-initialised last layer = the network zeroed): virtual = prior exactly."""
    from fwstab.training.module import LossConfig, StabModule

    net, _ = _net(["model.prior=gyroflow"])
    module = StabModule(net, None, None, LossConfig())
    B, T = 2, 6
    r = quat_exp(0.05 * torch.randn(B, T + 1, 3))
    p = quat_exp(0.02 * torch.randn(B, T + 1, 3))
    batch = {"flow": torch.randn(B, T, 2, 32, 56), "imu": torch.randn(B, T, 16, 6), "r": r, "prior": p}
    v = module(batch)
    assert quat_angle_between(v, p[:, :T]).max() < 1e-5
    with pytest.raises(ValueError, match="prior"):
        net.base(r, None)


def test_prior_path_matches_the_classical_smoothers():
    from fwstab.geometry.rotations import qangle_between, qexp
    from fwstab.smoothing.gyroflow_default import GyroflowDefault
    from fwstab.smoothing.lowpass import LowPass
    from fwstab.smoothing.plain3d import Plain3D
    from fwstab.training.windows import prior_path

    rng = np.random.default_rng(0)
    t = np.arange(120) / 60.0
    q = qexp(np.cumsum(rng.normal(0, 0.02, (120, 3)), axis=0))
    assert np.allclose(prior_path("none", t, q), q)
    assert qangle_between(prior_path("plain3d", t, q, 0.25), Plain3D(0.25).smooth(t, q)).max() < 1e-9
    assert qangle_between(prior_path("gyroflow", t, q), GyroflowDefault().smooth(t, q)).max() < 1e-9
    lp = LowPass(0.6).smooth(t, q)
    assert qangle_between(prior_path("lowpass", t, q, cutoff_hz=0.6), lp).max() < 1e-9
    with pytest.raises(ValueError, match="unknown prior"):
        prior_path("kalman", t, q)


def test_bank_members_are_time_constants_the_gyroflow_path_or_low_passes():
    from fwstab.training.windows import bank_member

    assert bank_member(0.25, online=False) == ("plain3d", 0.25)
    assert bank_member(0.25, online=True) == ("causal", 0.25)
    assert bank_member(-1.0, online=False) == ("gyroflow", 0.0)
    assert bank_member("lowpass:1.5", online=False) == ("lowpass", 1.5)
    for bad in ("lowpass:", "lowpass:-1", "lowpas:1", True):
        with pytest.raises(ValueError, match=r"window\.bank"):
            bank_member(bad, online=False)
    for offline_only in (-1.0, "lowpass:1.0"):
        with pytest.raises(ValueError, match="needs an offline prior"):
            bank_member(offline_only, online=True)


# ------------------------------------------------------------------------- windows and inference, tiny data
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return tiny_one_second_dataset(tmp_path_factory, "opts")


def _clip_windows(root, prior):
    from fwstab.data.dataset import Dataset
    from fwstab.motion.prepare import PreparedClip
    from fwstab.training.windows import ClipWindows, WindowConfig

    ds = Dataset.load(root)
    cid = ds.ids("train")[0]
    cache = sorted((root / "cache").glob("prepare-*"))[0]
    return ClipWindows(ds.clip(cid), PreparedClip(cache / cid), WindowConfig(length=12, stride=6, prior=prior))


def test_windows_carry_the_prior_relative_to_the_reference(tiny):
    from fwstab.geometry.rotations import qangle_between
    from fwstab.smoothing.plain3d import Plain3D

    root, _ = tiny
    none = _clip_windows(root, "none")
    w = none.window(6)
    assert torch.allclose(w["prior"], w["r"])
    cw = _clip_windows(root, "plain3d")
    mid = cw.cfg.rows // 2
    ft = cw.clip.frame_times().t_start
    t = ft + (cw.clip.camera.height - 1) / 2 / cw.clip.camera.height * cw.clip.meta.readout
    ref = Plain3D(0.25).smooth(t, cw.q_rows[:, mid])
    assert qangle_between(cw.q_prior, ref).max() < 1e-6
    w = cw.window(6)
    assert w["prior"].shape == w["r"].shape == (13, 4)
    assert quat_angle_between(w["r"][0], torch.tensor([1.0, 0, 0, 0])) < 1e-6
    # relative to the window's reference: r^-1 p is the same rotation in both frames
    from fwstab.geometry.quaternion import quat_conj, quat_mul

    rel_win = quat_mul(quat_conj(w["r"]), w["prior"]).double()
    rel_abs = quat_mul(quat_conj(torch.as_tensor(cw.q_rows[6:19, mid])), torch.as_tensor(cw.q_prior[6:19]))
    assert quat_angle_between(rel_win, rel_abs).max() < 1e-5


def test_model_method_with_the_network_zeroed_is_the_prior(tiny, tmp_path):
    """Inference (overlapping windows, blending) of an untrained prior network = the classical prior."""
    from fwstab.apps.train import train
    from fwstab.geometry.rotations import qangle_between, qmul
    from fwstab.methods.model import Model

    root, pcfg = tiny
    cfg = tiny_train_cfg(
        root,
        pcfg,
        tmp_path,
        [
            "model.dim=16",
            "model.prior=plain3d",
            "model.inputs.real_path=true",
            "model.head.bidirectional=false",
            "model.head.lookahead=2",
            "training.stages=[{name: s, steps: 1, lr: 0.0, losses: [smoothness]}]",
        ],
    )
    train(cfg)
    mm = Model(str(tmp_path / "checkpoints" / "last.ckpt"))
    with torch.no_grad():
        torch.nn.init.zeros_(mm.net.head.out.lin.weight)
        torch.nn.init.zeros_(mm.net.head.out.lin.bias)
    cw = _clip_windows(root, "plain3d")
    mid = cw.cfg.rows // 2
    q = cw.q_rows[:, mid]
    v = qmul(q, mm.corrections(cw.clip))
    # every frame, the last included (it keeps the previous frame's residual on the prior: zero here)
    assert qangle_between(v, cw.q_prior).max() < 1e-5


def _gt_case(weights):
    """A module with these loss weights and a batch whose target is a random path (B = 2, T = 8)."""
    from fwstab.training.module import LossConfig, StabModule

    net, _ = _net()
    module = StabModule(net, None, None, LossConfig(weights=weights))
    B, T = 2, 8
    target = quat_exp(0.05 * torch.randn(B, T + 1, 3))
    batch = {"q_target": target, "has_gt": torch.ones(B), "fps": torch.full((B,), 60.0)}
    batch |= {"q_rows": target[:, :, None], "r": target}
    return module, batch, target, (B, T)


def test_gt_jitter_loss_is_zero_on_the_target_and_off_by_default():
    from fwstab.training.module import LossConfig

    module, batch, target, (B, T) = _gt_case({"smoothness": 1.0, "gt_jitter": 2.0})
    assert float(module.compute_losses(batch, target[:, :T], ("gt_jitter",))["gt_jitter"]) < 1e-8
    shaky = quat_exp(0.05 * torch.randn(B, T, 3))
    assert float(module.compute_losses(batch, shaky, ("gt_jitter",))["gt_jitter"]) > 0.1
    assert "gt_jitter" not in LossConfig().weights


def test_windows_target_is_the_intended_path_in_the_gyro_world(tiny):
    from fwstab.metrics.evaluate import ground_truth_metrics

    root, _ = tiny
    cw = _clip_windows(root, "none")
    mid = cw.cfg.rows // 2
    ft = cw.clip.frame_times().t_start
    H = cw.clip.camera.height
    t = ft + np.linspace(0, H - 1, cw.cfg.rows)[mid] / H * cw.clip.meta.readout
    g = ground_truth_metrics(cw.clip, {"t": t, "q_virtual": cw.q_target, "q_real": cw.q_rows[:, mid]})
    assert g["jitter_deg_s"] < 1e-3 and g["deviation_deg"] < 1e-3
    w = cw.window(6)
    assert w["q_target"].shape == (13, 4)


def test_windows_carry_the_bank_relative_to_the_reference(tiny):
    from dataclasses import replace

    from fwstab.geometry.quaternion import quat_conj, quat_mul
    from fwstab.geometry.rotations import qangle_between
    from fwstab.smoothing.plain3d import Plain3D

    root, _ = tiny
    base = _clip_windows(root, "gyroflow")
    cw = type(base)(base.clip, base.prep, replace(base.cfg, bank=(0.1, 1.0)))
    assert "bank" not in base.window(6)
    mid = cw.cfg.rows // 2
    ft = cw.clip.frame_times().t_start
    t = ft + (cw.clip.camera.height - 1) / 2 / cw.clip.camera.height * cw.clip.meta.readout
    for k, tau in enumerate((0.1, 1.0)):
        assert qangle_between(cw.q_bank[:, k], Plain3D(tau).smooth(t, cw.q_rows[:, mid])).max() < 1e-6
    w = cw.window(6)
    assert w["bank"].shape == (13, 2, 4)
    rel_win = quat_mul(quat_conj(w["prior"])[:, None], w["bank"]).double()
    rel_abs = quat_mul(quat_conj(torch.as_tensor(cw.q_prior[6:19]))[:, None], torch.as_tensor(cw.q_bank[6:19]))
    assert quat_angle_between(rel_win, rel_abs).max() < 1e-5


def test_a_negative_bank_entry_is_the_gyroflow_path(tiny):
    """``window.bank`` entry < 0: that member is the gyroflow_default path (offline priors only)."""
    from dataclasses import replace

    from fwstab.geometry.rotations import qangle_between
    from fwstab.smoothing.gyroflow_default import GyroflowDefault
    from fwstab.smoothing.plain3d import Plain3D

    root, _ = tiny
    base = _clip_windows(root, "plain3d")
    cw = type(base)(base.clip, base.prep, replace(base.cfg, bank=(-1.0, 0.5)))
    mid = cw.cfg.rows // 2
    ft = cw.clip.frame_times().t_start
    t = ft + (cw.clip.camera.height - 1) / 2 / cw.clip.camera.height * cw.clip.meta.readout
    assert qangle_between(cw.q_bank[:, 0], GyroflowDefault().smooth(t, cw.q_rows[:, mid])).max() < 1e-6
    assert qangle_between(cw.q_bank[:, 1], Plain3D(0.5).smooth(t, cw.q_rows[:, mid])).max() < 1e-6
    with pytest.raises(ValueError, match="offline prior"):
        type(base)(base.clip, base.prep, replace(base.cfg, prior="causal", bank=(-1.0,)))


def test_gt_deviation_loss_is_the_mean_squared_angle_to_the_target():
    """The rate term alone is blind to a constant offset; the deviation term sees it (angle^2 in rad^2)."""
    module, batch, target, (B, T) = _gt_case({"gt_jitter": 1.0, "gt_deviation": 1.0})
    offset = torch.tensor([0.0, 0.0, 0.02])  # 0.02 rad about z, the same at every frame
    shifted = quat_mul(target[:, :T], quat_exp(offset).expand(B, T, 4))
    terms = module.compute_losses(batch, shifted, ("gt_jitter", "gt_deviation"))
    assert float(terms["gt_jitter"]) < 1e-8
    assert abs(float(terms["gt_deviation"]) - 0.02**2) < 1e-7


def test_windows_read_a_clip_on_the_video_clock_as_it_is(tiny):
    """A whole-flight sync moves the IMU onto the video clock (``meta.clock``, ``time_offset`` 0); the dataset's
    preparation still holds the raw log's single offset, which must not be applied a second time."""
    from dataclasses import replace

    from fwstab.data.clip import Clip
    from fwstab.imu.clock import ClockModel, to_video_clock

    root, _ = tiny
    ref = _clip_windows(root, "none")
    clip = ref.clip
    offset = float(ref.prep.sync()["offset"])
    assert abs(offset) > 1e-3  # the synthetic clip's log is off: the case is not trivial
    clock = ClockModel((offset,), 0.0, (), 0.0)
    imu = to_video_clock(clip.imu(), clock)
    mapped = Clip(clip.dir, replace(clip.meta, time_offset=0.0, clock=clock), {**clip._cache, "imu": imu})
    from fwstab.training.windows import ClipWindows

    got = ClipWindows(mapped, ref.prep, ref.cfg)
    np.testing.assert_allclose(got.q_rows, ref.q_rows, atol=1e-9)
    np.testing.assert_allclose(got.imu, ref.imu, atol=1e-5)


def test_a_log_made_in_memory_is_prepared_outside_the_datasets_cache(tiny, tmp_path):
    """A repaired or clock-mapped log (``Clip.with_imu``) is the run's: the model prepares it in a folder of its
    own, so the dataset's cache (read by training against imu.csv) never holds a preparation of it."""
    from fwstab.apps.train import train
    from fwstab.data.dataset import Dataset
    from fwstab.imu.data import ImuData
    from fwstab.methods.model import Model

    root, pcfg = tiny
    steps = "training.stages=[{name: s, steps: 1, lr: 0.0, losses: [smoothness]}]"
    train(tiny_train_cfg(root, pcfg, tmp_path, ["model.dim=16", steps]))
    mm = Model(str(tmp_path / "checkpoints" / "last.ckpt"))
    ds = Dataset.load(root)
    clip = ds.clip(ds.ids("train")[0])
    before = sorted(p.relative_to(root) for p in (root / "cache").rglob("*"))
    raw = mm._prepared(clip)
    assert raw.dir.is_relative_to(root / "cache")  # the clip as loaded: the dataset's preparation
    imu = clip.imu()
    derived = clip.with_imu(ImuData(imu.t, imu.gyro * 0.5, imu.accel))
    assert derived.imu_derived and not clip.imu_derived
    got = mm._prepared(derived)
    assert not got.dir.is_relative_to(root) and got.dir != raw.dir
    assert sorted(p.relative_to(root) for p in (root / "cache").rglob("*")) == before

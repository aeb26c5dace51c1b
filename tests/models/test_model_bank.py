"""The head mixes a bank of classical paths around the prior (``model.bank``) and can low-pass its
own outputs (``model.head.smooth_sigma``)."""

from __future__ import annotations

import math

import pytest
import torch
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_angle_between, quat_exp, quat_mul
from fwstab.models.heads import LstmHead, gaussian_smooth
from fwstab.training.checkpoint import build_network

torch.set_num_threads(1)


def _net(overrides=()):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose("train", overrides=["+variant=paper", "model.dim=32", *overrides])
    return build_network(OmegaConf.to_container(cfg.model, resolve=True)), cfg


def _inputs(B=2, T=6, K=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    r = quat_exp(0.05 * torch.randn(B, T, 3, generator=g))
    p = quat_exp(0.02 * torch.randn(B, T, 3, generator=g))
    bank = quat_mul(p[:, :, None], quat_exp(0.03 * torch.randn(B, T, K, 3, generator=g)))
    flow, imu = torch.randn(B, T, 2, 32, 56, generator=g), torch.randn(B, T, 16, 6, generator=g)
    return flow, imu, r, p, bank


def test_gaussian_smooth_keeps_constants_and_removes_nyquist():
    x = torch.full((1, 20, 2), 3.0)
    assert torch.allclose(gaussian_smooth(x, 2.0), x, atol=1e-6)
    alt = torch.tensor([(-1.0) ** i for i in range(40)]).reshape(1, 40, 1)
    y = gaussian_smooth(alt, 2.0)[:, 8:-8]  # away from the edges
    # the 3-sigma truncated discrete Gaussian (sigma 2, 13 taps) passes the alternating sequence with gain
    # |sum (-1)^k g_k| = 8e-4 (-62 dB); the untruncated one would be ~3e-9
    assert 1e-4 < y.abs().max() < 2e-3
    ramp = torch.arange(30.0).reshape(1, 30, 1)
    assert torch.allclose(gaussian_smooth(ramp, 1.5)[:, 6:-6], ramp[:, 6:-6], atol=1e-4)  # linear passes
    assert gaussian_smooth(alt, 0.0) is alt


def test_smoothed_head_output_has_no_frame_to_frame_noise():
    torch.manual_seed(0)
    raw, smooth = LstmHead(8, hidden=16, layers=1), LstmHead(8, hidden=16, layers=1, smooth_sigma=3.0)
    smooth.load_state_dict(raw.state_dict())
    for h in (raw, smooth):
        torch.nn.init.normal_(h.out.lin.weight, std=0.05)
    x = torch.randn(1, 40, 8)
    with torch.no_grad():
        a, b = raw(x), smooth(x)

    def hf(q):  # RMS second difference of the rotation vector: frame-to-frame noise
        from fwstab.geometry.quaternion import quat_log

        v = quat_log(q)
        return (v[:, 2:] - 2 * v[:, 1:-1] + v[:, :-2]).pow(2).mean().sqrt()

    assert hf(b) < 0.1 * hf(a)


def test_bank_network_zeroed_is_the_prior_and_one_weight_selects_a_member():
    net, cfg = _net(["model.prior=gyroflow", "model.bank=[0.1,0.5,1.0]", "model.inputs.real_path=true"])
    assert net.bank == 3 and list(cfg.window.bank) == [0.1, 0.5, 1.0]
    assert net.head.out.lin.out_features == 3 + 3
    assert net.head.lstm.input_size == net.fusion.out_dim + 6 + 9
    flow, imu, r, p, bank = _inputs()
    d = net(flow, imu, r=r, prior=p, bank=bank)
    assert d.shape == (2, 6, 4)
    assert quat_angle_between(quat_mul(p, d), p).max() < 1e-6  # zero-initialised: the prior
    with torch.no_grad():  # weight of member 1 = 2 tanh(b / 2) = 1 exactly: the output is that member
        net.head.out.lin.bias[3 + 1] = 2.0 * math.atanh(0.5)
    v = quat_mul(p, net(flow, imu, r=r, prior=p, bank=bank))
    assert quat_angle_between(v, bank[:, :, 1]).max() < 1e-5
    with torch.no_grad():  # half-way: the geodesic midpoint between prior and member
        net.head.out.lin.bias[3 + 1] = 2.0 * math.atanh(0.25)
    v = quat_mul(p, net(flow, imu, r=r, prior=p, bank=bank))
    half = quat_angle_between(p, bank[:, :, 1]) / 2
    assert torch.allclose(quat_angle_between(v, p), half, atol=1e-5)
    assert torch.allclose(quat_angle_between(v, bank[:, :, 1]), half, atol=1e-5)
    with pytest.raises(ValueError, match="bank"):
        net(flow, imu, r=r, prior=p)


def test_bank_needs_a_prior():
    with pytest.raises(InputError, match="prior"):
        _net(["model.prior=none", "model.bank=[0.5]"])


def test_zero_weight_losses_are_not_computed(monkeypatch):
    """A term with weight 0 costs nothing in training (the image-domain losses dominate a step)."""
    from fwstab.training import module as mod

    net, _ = _net()
    m = mod.StabModule(net, None, None, mod.LossConfig(weights={"smoothness": 1.0, "reconstruction": 0.0}))
    seen = {}
    monkeypatch.setattr(m, "compute_losses", lambda batch, v, names, corr=None: seen.setdefault("n", names) and {})

    class _T:
        def __init__(self) -> None:
            self.optimizers = [torch.optim.SGD([torch.zeros(1, requires_grad=True)], lr=0.1)]

    monkeypatch.setattr(mod.StabModule, "trainer", _T(), raising=False)
    monkeypatch.setattr(m, "outputs", lambda b: (torch.zeros(1, 3, 4, requires_grad=True), None))
    monkeypatch.setattr(m, "log", lambda *a, **k: None)
    monkeypatch.setattr(m, "_log_step_scalars", lambda s: None)
    m.active_losses = ("smoothness", "reconstruction")
    m.training_step({}, 0)
    assert seen["n"] == ("smoothness",)


def test_causal_smooth_uses_the_past_only():
    from fwstab.models.heads import causal_smooth

    x = torch.randn(1, 30, 2)
    y = causal_smooth(x, 3.0)
    x2 = x.clone()
    x2[:, 11:] += 5.0
    assert torch.allclose(causal_smooth(x2, 3.0)[:, :11], y[:, :11])
    assert not torch.allclose(causal_smooth(x2, 3.0)[:, 11], y[:, 11])
    c = torch.full((1, 20, 1), 2.0)
    assert torch.allclose(causal_smooth(c, 3.0), c, atol=1e-6)


def test_online_network_never_sees_beyond_its_lookahead():
    """The online model: causal attention, a stacked look-ahead of 2 steps (step t + 2 holds the flow / IMU of
    frames t + 2 -> t + 3), causal output smoothing: its correction at t ignores every input after that."""
    net, _ = _net(
        [
            "model.prior=causal",
            "model.bank=[0.1,0.5,1.0]",
            "model.inputs.real_path=true",
            "model.fusion.lookahead=0",
            "model.head.lookahead=2",
            "model.head.lookahead_mode=stack",
            "model.head.smooth_sigma=3",
            "model.head.smooth_mode=causal",
        ]
    )
    torch.manual_seed(0)
    torch.nn.init.normal_(net.head.out.lin.weight, std=0.1)
    flow, imu, r, p, bank = _inputs(B=1, T=16)
    with torch.no_grad():
        d = net(flow, imu, r=r, prior=p, bank=bank)
        t = 7
        late = [x.clone() for x in (flow, imu, r, p, bank)]
        for x in late:
            x[:, t + 3 :] = x[:, t + 3 :] + 0.5 * torch.randn_like(x[:, t + 3 :])
        f2, i2, r2, p2, b2 = late
        r2, p2 = r2 / r2.norm(dim=-1, keepdim=True), p2 / p2.norm(dim=-1, keepdim=True)
        b2 = b2 / b2.norm(dim=-1, keepdim=True)
        d2 = net(f2, i2, r=r2, prior=p2, bank=b2)
        assert torch.allclose(d2[:, : t + 1], d[:, : t + 1], atol=1e-6)
        f3 = flow.clone()
        f3[:, t + 2] += 1.0  # the last step frame t may see
        assert not torch.allclose(net(f3, imu, r=r, prior=p, bank=bank)[:, t], d[:, t], atol=1e-7)
    offline, _ = _net(["model.prior=gyroflow"])
    assert offline.fusion.v_from_i.lookahead is None


def test_per_axis_bank_weights_mix_each_axis_separately():
    """``model.bank_per_axis``: 3K weights; weight 1 on one axis of one member takes that axis of its log-offset
    only; equal weights on the three axes are the scalar mixture; off by default (K weights)."""
    from fwstab.geometry.quaternion import quat_conj, quat_log

    base, _ = _net(["model.prior=gyroflow", "model.bank=[0.1,0.5,1.0]", "model.inputs.real_path=true"])
    assert not base.bank_per_axis and base.head.out.lin.out_features == 3 + 3
    net, cfg = _net(
        ["model.prior=gyroflow", "model.bank=[0.1,0.5,1.0]", "model.inputs.real_path=true", "model.bank_per_axis=true"]
    )
    assert net.bank_per_axis and net.head.out.lin.out_features == 3 + 9
    assert net.head.lstm.input_size == base.head.lstm.input_size  # the inputs are unchanged
    flow, imu, r, p, bank = _inputs()
    d = net(flow, imu, r=r, prior=p, bank=bank)
    assert quat_angle_between(quat_mul(p, d), p).max() < 1e-6  # zero-initialised: the prior
    off = quat_log(quat_mul(quat_conj(p), bank[:, :, 1]))  # member 1's log-offset (B, T, 3)
    with torch.no_grad():  # member 1, axis z (roll) only: weight 2 tanh(b / 2) = 1
        net.head.out.lin.bias[3 + 3 * 1 + 2] = 2.0 * math.atanh(0.5)
    got = quat_log(net(flow, imu, r=r, prior=p, bank=bank))
    assert torch.allclose(got[..., :2], torch.zeros_like(got[..., :2]), atol=1e-6)
    assert torch.allclose(got[..., 2], off[..., 2], atol=1e-6)
    with torch.no_grad():  # the same weight on all three axes of member 1: that member, as the scalar head does
        net.head.out.lin.bias[3 + 3 : 3 + 6] = 2.0 * math.atanh(0.5)
    v = quat_mul(p, net(flow, imu, r=r, prior=p, bank=bank))
    assert quat_angle_between(v, bank[:, :, 1]).max() < 1e-5
    # the flag travels with the checkpoint's model config (old configs lack it: off)
    m = OmegaConf.to_container(cfg.model, resolve=True)
    assert build_network(m).bank_per_axis
    m.pop("bank_per_axis")
    assert not build_network(m).bank_per_axis

"""The five training losses (SPEC 6) at known cases, their gradients and batch broadcasting."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F

torch.set_num_threads(1)

from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO, PinholeCamera  # noqa: E402
from fwstab.geometry.quaternion import (  # noqa: E402
    quat_exp,
    quat_from_axis_angle,
    quat_identity,
    quat_mul,
    quat_normalize,
)
from fwstab.losses import (  # noqa: E402
    distortion_loss,
    flow_consistency_loss,
    protrusion_distance,
    protrusion_loss,
    reconstruction_loss,
    reconstruction_terms,
    smoothness_loss,
    smoothness_terms,
    stabilized_flows,
)
from fwstab.losses._sampling import pixel_grid, sample_pixels  # noqa: E402
from fwstab.losses.protrusion import lookahead_weights  # noqa: E402
from fwstab.motion.rotational_flow import rotational_flow  # noqa: E402
from fwstab.warp.core import output_K  # noqa: E402

D64 = torch.float64
PIN = PinholeCamera(width=40, height=30, fx=36.0, fy=36.0, cx=19.5, cy=14.5)
FISH = WALKSNAIL_AVATAR_PRO.scaled(48, 27)
Y_AXIS = torch.tensor([0.0, 1.0, 0.0], dtype=D64)


def _rot(axis, deg: float, dtype=D64) -> torch.Tensor:
    return quat_from_axis_angle(torch.as_tensor(axis, dtype=D64), math.radians(deg)).to(dtype)


def _jitter_rows(T: int, R: int, readout: float = 0.5, amp: float = 0.02, phase: float = 0.0) -> torch.Tensor:
    """Per-row real orientations ``(T, R, 4)`` of a smooth jitter, rows read over ``readout`` frames."""
    tt = torch.arange(T, dtype=D64)[:, None] + readout * torch.linspace(0, 1, R, dtype=D64)[None]
    tt = tt + phase
    rv = torch.stack([amp * torch.sin(1.3 * tt), amp * torch.cos(0.9 * tt + 0.3), 0.5 * amp * torch.sin(2.1 * tt)], -1)
    return quat_exp(rv)


def _flows(cam, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """True rotational forward/backward flows ``(1, T-1, 2, h, w)`` of per-row orientations ``(T, R, 4)``."""
    T = q.shape[0]
    ff = torch.stack([torch.from_numpy(rotational_flow(cam, q[t], q[t + 1])) for t in range(T - 1)])
    fb = torch.stack([torch.from_numpy(rotational_flow(cam, q[t + 1], q[t])) for t in range(T - 1)])
    return ff[None], fb[None]


def _texture(B: int, T: int, h: int, w: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(B * T, 3, h, w, generator=g, dtype=D64)
    k = torch.ones(3, 1, 5, 5, dtype=D64) / 25.0
    x = F.conv2d(F.pad(x, (2, 2, 2, 2), mode="reflect"), k, groups=3)
    return ((x - x.mean()) * 4 + 0.5).clamp(0, 1).reshape(B, T, 3, h, w)


# ---------------------------------------------------------------------------------------------- sampling


def test_sampling_pixel_centres_are_exact_and_validity():
    img = torch.rand(1, 2, 5, 7, dtype=D64)
    p = pixel_grid(5, 7, D64)[None]
    out, valid = sample_pixels(img, p)
    assert torch.equal(out, img) or torch.allclose(out, img, atol=1e-15)
    assert valid.all()
    half = torch.tensor([[[[0.5, 0.0], [6.0, 4.0], [6.2, 1.0], [-0.3, 1.0]]]], dtype=D64)
    out, valid = sample_pixels(img, half)
    assert torch.allclose(out[0, :, 0, 0], 0.5 * (img[0, :, 0, 0] + img[0, :, 0, 1]))
    assert valid.tolist() == [[[True, True, False, False]]]


# -------------------------------------------------------------------------------------------- smoothness


def test_smoothness_zero_for_constant_path_and_sign_flips():
    q = quat_exp(torch.tensor([0.1, -0.2, 0.3], dtype=D64))
    v = q.expand(2, 6, 4).clone()
    v[:, 1::2] *= -1  # the same rotations with flipped signs
    assert smoothness_loss(v).item() < 1e-14


def test_smoothness_constant_angular_velocity():
    w = torch.tensor([0.01, -0.02, 0.005], dtype=D64)
    t = torch.arange(7, dtype=D64)
    v = quat_mul(quat_exp(torch.tensor([0.1, 0.2, -0.3], dtype=D64)), quat_exp(t[:, None] * w))[None]
    c0, c1 = smoothness_terms(v)
    assert c1.item() < 1e-20
    assert c0.item() == pytest.approx(2 * math.sin(w.norm().item() / 4), rel=1e-12)  # d = 2 sin(theta/4)
    assert smoothness_loss(v, 1.0, 4.0).item() == pytest.approx(c0.item(), rel=1e-12)
    assert smoothness_loss(v, 2.5, 4.0).item() == pytest.approx(2.5 * c0.item(), rel=1e-12)


def test_smoothness_c1_for_an_angular_acceleration():
    # steps of angle a then b about one axis: C1 = d(step_b, step_a)^2 = (2 sin(|b - a| / 4))^2
    ang = torch.tensor([0.0, 0.02, 0.05], dtype=D64)
    v = quat_from_axis_angle(Y_AXIS, ang)[None]
    c0, c1 = smoothness_terms(v)
    assert c1.item() == pytest.approx((2 * math.sin(0.01 / 4)) ** 2, rel=1e-9)
    assert c0.item() == pytest.approx((2 * math.sin(0.02 / 4) + 2 * math.sin(0.03 / 4)) / 2, rel=1e-12)


def test_smoothness_short_sequences():
    v = quat_identity(2, 1)
    assert smoothness_loss(v).item() == 0.0
    v2 = torch.stack([quat_identity(2), _rot([0, 1, 0], 2.0).expand(2, 4)], 1)
    c0, c1 = smoothness_terms(v2)
    assert c1.item() == 0.0 and c0.item() > 0


# -------------------------------------------------------------------------------------------- distortion


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_distortion_knee(dtype):
    r = quat_exp(torch.tensor([0.2, -0.1, 0.05], dtype=D64)).to(dtype)[None, None]

    def loss(deg):
        return distortion_loss(quat_mul(_rot([1, 0.3, 0], deg, dtype), r), r).item()

    th = math.radians
    assert loss(6.0) == pytest.approx(0.5 * th(6.0) ** 2, rel=1e-4)  # the knee: sigmoid = 0.5
    assert loss(1.0) < 1e-3 * th(1.0) ** 2  # measured 4.9e-8 = 1.6e-4 theta^2
    assert loss(12.0) == pytest.approx(th(12.0) ** 2, rel=1e-4)  # sigmoid(10.5) = 0.99997
    assert loss(0.0) == pytest.approx(0.0, abs=1e-12)


def test_distortion_mean_over_frames_and_order():
    r = quat_identity(1, 2)
    v = torch.stack([_rot([0, 1, 0], 12.0), _rot([0, 1, 0], 0.0)])[None]
    assert distortion_loss(v, r).item() == pytest.approx(0.5 * math.radians(12) ** 2, rel=1e-4)
    assert distortion_loss(v, r).item() == pytest.approx(distortion_loss(r, v).item(), rel=1e-12)


# ------------------------------------------------------------------------------------------- protrusion


@pytest.mark.parametrize("cam", [PIN, FISH], ids=["pinhole", "fisheye"])
def test_protrusion_zero_inside(cam):
    q = _jitter_rows(4, 5)[None]
    v = q[:, :, 2]  # v = r (mid row)
    assert protrusion_loss(v, q, cam, alpha=0.85).item() == 0.0
    p = protrusion_distance(quat_identity(1, 1), quat_identity(1, 1, 1), cam)
    if cam is PIN:  # undistorted, same focal length: the window edge is 0.15 half-widths inside
        assert p.item() == pytest.approx(-0.15, abs=1e-9)
    else:
        assert p.item() < -0.15  # the fisheye squeezes the pinhole window inwards (measured -0.174)


@pytest.mark.parametrize("cam", [PIN, FISH], ids=["pinhole", "fisheye"])
def test_protrusion_grows_when_window_leaves(cam):
    qr = quat_identity(1, 3, 1)
    degs = (6.0, 10.0, 15.0) if cam is PIN else (25.0, 35.0, 45.0)
    losses = [protrusion_loss(_rot(Y_AXIS, d).expand(1, 3, 4), qr, cam).item() for d in degs]
    assert 0 < losses[0] < losses[1] < losses[2]
    # one frame, pinhole: loss = p^2 / alpha^2 exactly
    v = _rot(Y_AXIS, 8.0)[None, None]
    p = protrusion_distance(v, qr[:, :1], PIN).item()
    assert p > 0
    assert protrusion_loss(v, qr[:, :1], PIN).item() == pytest.approx(p**2 / 0.85**2, rel=1e-12)


def test_protrusion_lookahead_weights_renormalise_at_the_end():
    T = 4
    v = quat_identity(1, T).clone()
    v[0, 2] = _rot(Y_AXIS, 8.0)
    qr = quat_identity(1, T, 1)
    pen = protrusion_distance(v[:, 2], qr[:, 2], PIN).item() ** 2 / 0.85**2
    g = [math.exp(-(i**2) / (2 * 2.5**2)) for i in range(4)]
    expected = (g[2] / sum(g[:4]) + g[1] / sum(g[:3]) + g[0] / sum(g[:2])) * pen / T
    assert protrusion_loss(v, qr, PIN).item() == pytest.approx(expected, rel=1e-12)
    idx, w = lookahead_weights(T, 10, 2.5)
    assert idx.shape == (T, 11) and torch.allclose(w.sum(-1), torch.ones(T, dtype=D64))
    assert (w[1, 3:] == 0).all()
    # horizon 0: the plain per-frame mean
    assert protrusion_loss(v, qr, PIN, horizon=0).item() == pytest.approx(pen / T, rel=1e-12)


def test_protrusion_current_virtual_camera_lookahead():
    # the real camera turns away at frame 2 while the virtual one stays: "current" mode sees it from t = 0
    T = 3
    v = quat_identity(1, T)
    qr = quat_identity(1, T, 1).clone()
    qr[0, 2, 0] = _rot(Y_AXIS, 8.0)
    fut = protrusion_loss(v, qr, PIN, virtual_at="future")
    cur = protrusion_loss(v, qr, PIN, virtual_at="current")
    assert fut.item() > 0 and cur.item() > 0
    with pytest.raises(ValueError, match="virtual_at"):
        protrusion_loss(v, qr, PIN, virtual_at="past")


# ------------------------------------------------------------------------------------- flow consistency


@pytest.mark.parametrize("cam", [PIN, FISH], ids=["pinhole", "fisheye"])
def test_flow_consistency_zero_when_stabilized(cam):
    T, R = 3, 9
    q = _jitter_rows(T, R)
    ff, fb = _flows(cam, q)
    v_still = q[0, R // 2].expand(1, T, 4)  # v_t = v_{t+1}: the stabilized video does not move
    v_follow = q[None, :, R // 2]  # the virtual camera follows the jitter
    still = flow_consistency_loss(ff, fb, v_still, q[None], cam).item()
    follow = flow_consistency_loss(ff, fb, v_follow, q[None], cam).item()
    # measured: pinhole 6.6e-6, fisheye 1.8e-5 (bilinear sampling of the backward flow, float32 flows)
    assert still < 5e-5
    assert follow > 200 * still
    # the magnitude term alone (fb_weight 0) is the fixed-point / float32 residual, ~1e-6
    mag = flow_consistency_loss(ff, fb, v_still, q[None], cam, fb_weight=0.0).item()
    assert mag < 5e-6
    if cam is PIN:  # following the jitter, the stabilized flow is about the raw flow over f
        raw = (ff.to(D64).norm(dim=2) / cam.fx).mean().item()
        mag_follow = flow_consistency_loss(ff, fb, v_follow, q[None], cam, fb_weight=0.0).item()
        assert mag_follow == pytest.approx(raw, rel=0.1)
    # float32 gives the same
    f32 = flow_consistency_loss(ff, fb, v_follow.float(), q[None].float(), cam)
    assert f32.dtype == torch.float32 and f32.item() == pytest.approx(follow, rel=1e-4)


def test_flow_consistency_scale_free_and_camera_rescaled():
    T, R = 2, 5
    q = _jitter_rows(T, R)
    ff, fb = _flows(PIN, q)
    v = q[None, :, R // 2]
    base = flow_consistency_loss(ff, fb, v, q[None], PIN).item()
    big = PIN.scaled(80, 60)
    K2 = output_K(big, 1.0)  # the output at twice the resolution: same value
    assert flow_consistency_loss(ff, fb, v, q[None], PIN, K_out=K2).item() == pytest.approx(base, rel=1e-9)
    # the camera given at another resolution is rescaled to the flow's
    assert flow_consistency_loss(ff, fb, v, q[None], big).item() == pytest.approx(base, rel=1e-9)


def test_flow_consistency_foreground_mask_removes_corruption():
    T, R = 2, 5
    q = _jitter_rows(T, R)
    ff, fb = _flows(PIN, q)
    v = q[0, R // 2].expand(1, T, 4)
    mask = torch.zeros(1, T - 1, 30, 40)
    mask[..., 8:16, 10:22] = 1.0
    bad = ff.clone()
    bad[:, :, :, 8:16, 10:22] += torch.tensor([3.0, -2.0])[:, None, None]  # a "moving object"
    clean_masked = flow_consistency_loss(ff, fb, v, q[None], PIN, fg_mask=mask).item()
    bad_masked = flow_consistency_loss(bad, fb, v, q[None], PIN, fg_mask=mask).item()
    bad_unmasked = flow_consistency_loss(bad, fb, v, q[None], PIN).item()
    assert bad_unmasked > 1e-2  # measured 0.017 (masked: 5.7e-6, identical to the clean flow)
    assert bad_masked == pytest.approx(clean_masked, rel=1e-12, abs=1e-15)
    assert bad_masked < 5e-5


def test_flow_consistency_forward_backward_term():
    T, R = 2, 5
    q = _jitter_rows(T, R)
    ff, fb = _flows(PIN, q)
    v = q[0, R // 2].expand(1, T, 4)
    bad_b = fb + 1.5  # an inconsistent backward flow: only the end-point-error term sees it
    a = flow_consistency_loss(ff, bad_b, v, q[None], PIN, fb_weight=0.0).item()
    b = flow_consistency_loss(ff, fb, v, q[None], PIN, fb_weight=0.0).item()
    assert a == pytest.approx(b, rel=1e-12)
    epe = flow_consistency_loss(ff, bad_b, v, q[None], PIN).item() - a
    assert epe == pytest.approx(1.5 * math.sqrt(2) / 36.0, rel=0.05)  # 1.5 px in x and y, over f = 36
    s_f, _, valid = stabilized_flows(ff, fb, v, q[None], PIN)
    assert s_f.shape == (1, 1, 30, 40, 2) and valid.shape == (1, 1, 30, 40)
    with pytest.raises(ValueError, match="flows"):
        flow_consistency_loss(ff, fb[..., :-1], v, q[None], PIN)


# ---------------------------------------------------------------------------------------- reconstruction


CAM_REC = PinholeCamera(width=48, height=36, fx=40.0, fy=40.0, cx=23.5, cy=17.5)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_reconstruction_identity_is_zero(dtype):
    I = _texture(1, 2, 36, 48).to(dtype)
    qr = quat_identity(1, 2, 1, dtype=dtype)
    t = reconstruction_terms(I, quat_identity(1, 2, dtype=dtype), qr, CAM_REC)
    tol = 1e-8 if dtype == torch.float64 else 1e-5  # measured ssim 2.7e-9 (kornia's eps) / grad 0 in float64
    assert abs(t["ssim"].item()) < tol and t["grad"].item() < tol
    assert t["valid_fraction"].item() == 1.0


def test_reconstruction_grows_when_v_differs():
    I = _texture(1, 2, 36, 48)
    qr = quat_identity(1, 2, 1)
    same = reconstruction_loss(I, quat_identity(1, 2), qr, CAM_REC).item()
    v = _rot([0.3, 1.0, 0.2], 1.0).expand(1, 2, 4).clone().requires_grad_()
    t = reconstruction_terms(I, v, qr, CAM_REC)
    assert t["ssim"].item() > 0.02 and t["grad"].item() > 0.01  # measured 0.075 and 0.028
    assert t["valid_fraction"].item() < 1.0
    loss = reconstruction_loss(I, v, qr, CAM_REC)
    assert loss.item() > same + 0.05
    loss.backward()
    assert torch.isfinite(v.grad).all() and v.grad.abs().sum() > 0


def test_reconstruction_rolling_shutter_and_fisheye_v_equals_r():
    # v = r with a rolling shutter (or a fisheye source) is not the identity: two bilinear resamplings at
    # sub-pixel offsets remain (measured: RS ssim 0.043; fisheye ssim 0.059 on 60 % valid pixels)
    I = _texture(1, 1, 36, 48)
    R = 9
    tt = torch.linspace(0, 1, R, dtype=D64)
    qrs = quat_exp(torch.stack([0.01 * tt, 0.02 * tt, 0 * tt], -1))[None, None]
    t = reconstruction_terms(I, qrs[:, :, R // 2], qrs, CAM_REC)
    assert 0 < t["ssim"].item() < 0.2
    If = _texture(1, 1, 27, 48)
    t = reconstruction_terms(If, quat_identity(1, 1), quat_identity(1, 1, 1), FISH)
    assert 0 < t["ssim"].item() < 0.2 and 0.3 < t["valid_fraction"].item() < 1.0
    # frames at another resolution than the camera: the camera is rescaled
    t2 = reconstruction_terms(_texture(1, 1, 18, 24), quat_identity(1, 1), quat_identity(1, 1, 1), CAM_REC)
    assert abs(t2["ssim"].item()) < 1e-9


# --------------------------------------------------------------------------- gradients and broadcasting


def _rand_path(B: int, T: int, scale: float, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return quat_exp(scale * torch.randn(B, T, 3, generator=g, dtype=D64))


def test_gradcheck_smoothness_and_distortion():
    v = _rand_path(1, 4, 0.05, 1).requires_grad_()
    assert torch.autograd.gradcheck(lambda x: smoothness_loss(x), (v,))
    r = _rand_path(1, 4, 0.05, 2)
    offsets = torch.tensor([[0.1, 0.0, 0.0], [0.0, 0.12, 0.0], [0.0, 0.0, 0.05], [0.2, 0.1, 0.0]], dtype=D64)
    v2 = quat_mul(quat_exp(offsets)[None], r)  # 5.7, 6.9, 2.9 and 12.8 degrees: both sides of the knee
    v2 = v2.detach().requires_grad_()
    assert torch.autograd.gradcheck(lambda x: distortion_loss(x, r), (v2,))


def test_gradcheck_protrusion():
    qr = _jitter_rows(3, 3, amp=0.03)[None]  # rolling shutter: the row fixed point is differentiated too
    v = torch.stack([_rot(Y_AXIS, 8.0), _rot([0.2, 1, 0], 6.0), _rot([0, 0, 1], 2.0)])[None]
    v = quat_mul(qr[:, :, 1], v).detach().requires_grad_()
    assert protrusion_distance(v, qr, PIN)[0, :2].min().item() > 0.05
    assert torch.autograd.gradcheck(lambda x: protrusion_loss(x, qr, PIN, horizon=2), (v,))
    assert torch.autograd.gradcheck(lambda x: protrusion_loss(x, qr, PIN, horizon=2, virtual_at="current"), (v,))


def test_gradcheck_flow_consistency():
    cam = PinholeCamera(width=8, height=6, fx=7.0, fy=7.0, cx=3.5, cy=2.5)
    q = _jitter_rows(2, 3, amp=0.05)
    ff, fb = _flows(cam, q)
    v = _rand_path(1, 2, 0.03, 3).requires_grad_()
    assert torch.autograd.gradcheck(lambda x: flow_consistency_loss(ff, fb, x, q[None], cam), (v,))


_AT_MINIMUM = ("smoothness", "distortion", "protrusion")


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("identity", [False, True])
@pytest.mark.parametrize("name", [*_AT_MINIMUM, "flow", "reconstruction"])
def test_gradients_finite_at_v_equals_r(name, identity, dtype):
    # v = r exactly: zero angles and distances, where acos / sqrt would have infinite slopes
    r = quat_identity(2, 4, dtype=dtype) if identity else _rand_path(2, 4, 0.05, 4).to(dtype)
    q = r[:, :, None].expand(2, 4, 3, 4)
    ff = torch.zeros(2, 3, 2, 30, 40, dtype=dtype)
    at = r[:, :1].expand(2, 4, 4).contiguous() if name == "smoothness" else r  # a constant path there
    v = at.clone().requires_grad_()
    if name == "smoothness":
        loss = smoothness_loss(v)
    elif name == "distortion":
        loss = distortion_loss(v, r)
    elif name == "protrusion":
        loss = protrusion_loss(v, q, PIN)
    elif name == "flow":
        loss = flow_consistency_loss(ff, ff, v, q, PIN)
    else:
        loss = reconstruction_loss(_texture(2, 4, 36, 48).to(dtype), v, q, CAM_REC)
    loss.backward()
    assert torch.isfinite(v.grad).all()
    if name in _AT_MINIMUM:
        assert v.grad.abs().max().item() < 1e-6


def test_losses_broadcast_over_batch():
    T, R = 3, 5
    qa, qb = _jitter_rows(T, R), _jitter_rows(T, R, phase=1.7)
    q = torch.stack([qa, qb])
    r = q[:, :, R // 2]
    v = quat_normalize(quat_mul(r, quat_exp(torch.tensor([0.09, -0.05, 0.02], dtype=D64))))
    ffa, fba = _flows(PIN, qa)
    ffb, fbb = _flows(PIN, qb)
    ff, fb = torch.cat([ffa, ffb]), torch.cat([fba, fbb])
    I = _texture(2, T, 36, 48)
    cases = {
        "smoothness": lambda s: smoothness_loss(v[s]),
        "distortion": lambda s: distortion_loss(v[s], r[s]),
        "protrusion": lambda s: protrusion_loss(quat_mul(v[s], _rot(Y_AXIS, 6.0)), q[s], PIN),
        "flow": lambda s: flow_consistency_loss(ff[s], fb[s], v[s], q[s], PIN),
        "reconstruction": lambda s: reconstruction_loss(I[s], v[s], q[s], CAM_REC),
    }
    for name, fn in cases.items():
        both = fn(slice(None))
        assert both.ndim == 0, name
        each = 0.5 * (fn(slice(0, 1)) + fn(slice(1, 2)))
        assert both.item() == pytest.approx(each.item(), rel=1e-9, abs=1e-15), name
        assert both.item() > 0, name

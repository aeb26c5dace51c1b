"""Quaternion utilities (fwstab.geometry.quaternion): SPEC 2 conventions with numbers.

``(w, x, y, z)``, Hamilton product, ``v_world = R(q) v_cam``, rotation vectors = axis * angle (rad).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from fwstab.geometry.quaternion import (
    matrix_to_quat,
    quat_angle,
    quat_angle_between,
    quat_canonical,
    quat_conj,
    quat_distance,
    quat_exp,
    quat_from_axis_angle,
    quat_from_euler,
    quat_identity,
    quat_inv,
    quat_log,
    quat_mul,
    quat_normalize,
    quat_rotate,
    quat_slerp,
    quat_to_euler,
    quat_to_matrix,
)

F64 = torch.float64


def rand_quat(n: int, seed: int = 0, dtype=F64) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return quat_normalize(torch.randn(n, 4, generator=g, dtype=F64)).to(dtype)


def rand_axis(n: int, seed: int = 1) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    a = torch.randn(n, 3, generator=g, dtype=F64)
    return a / a.norm(dim=-1, keepdim=True)


def same_rotation(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Max over the batch of min(|a - b|, |a + b|)."""
    return quat_distance(a, b).max()


def rot_x(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# ------------------------------------------------------------------------------------------ basics
def test_identity_shape_and_value():
    q = quat_identity(2, 3)
    assert q.shape == (2, 3, 4) and q.dtype == F64
    assert torch.equal(q[1, 2], torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=F64))
    assert quat_identity(dtype=torch.float32).shape == (4,)


def test_mul_known_values_hamilton():
    # i * j = k, j * i = -k, i * i = -1 (Hamilton convention, w first)
    i = torch.tensor([0.0, 1, 0, 0], dtype=F64)
    j = torch.tensor([0.0, 0, 1, 0], dtype=F64)
    k = torch.tensor([0.0, 0, 0, 1], dtype=F64)
    assert torch.equal(quat_mul(i, j), k)
    assert torch.equal(quat_mul(j, i), -k)
    assert torch.equal(quat_mul(i, i), torch.tensor([-1.0, 0, 0, 0], dtype=F64))
    a = torch.tensor([1.0, 2, 3, 4], dtype=F64)
    b = torch.tensor([5.0, 6, 7, 8], dtype=F64)
    # worked by hand: (1 + 2i + 3j + 4k)(5 + 6i + 7j + 8k) = -60 + 12i + 30j + 24k
    assert torch.equal(quat_mul(a, b), torch.tensor([-60.0, 12, 30, 24], dtype=F64))


def test_mul_associative_and_identity():
    a, b, c = rand_quat(200, 1), rand_quat(200, 2), rand_quat(200, 3)
    lhs = quat_mul(quat_mul(a, b), c)
    rhs = quat_mul(a, quat_mul(b, c))
    assert (lhs - rhs).abs().max() < 1e-14
    e = quat_identity(200)
    assert (quat_mul(a, e) - a).abs().max() == 0
    assert (quat_mul(e, a) - a).abs().max() == 0


def test_mul_composes_matrices_apply_b_first():
    a, b = rand_quat(100, 4), rand_quat(100, 5)
    assert (quat_to_matrix(quat_mul(a, b)) - quat_to_matrix(a) @ quat_to_matrix(b)).abs().max() < 1e-14


def test_conj_is_inverse():
    q = rand_quat(300, 6)
    e = quat_identity(300)
    assert (quat_mul(q, quat_conj(q)) - e).abs().max() < 1e-15
    assert (quat_mul(quat_conj(q), q) - e).abs().max() < 1e-15
    assert quat_inv is quat_conj
    assert torch.equal(quat_conj(torch.tensor([1.0, 2, 3, 4])), torch.tensor([1.0, -2, -3, -4]))
    R = quat_to_matrix(q)
    assert (quat_to_matrix(quat_conj(q)) - R.transpose(-1, -2)).abs().max() < 1e-15


def test_normalize_and_canonical():
    q = torch.tensor([[0.0, 0.0, 3.0, 4.0], [-2.0, 0.0, 0.0, 0.0]], dtype=F64)
    n = quat_normalize(q)
    assert torch.allclose(n, torch.tensor([[0.0, 0.0, 0.6, 0.8], [-1.0, 0.0, 0.0, 0.0]], dtype=F64))
    c = quat_canonical(rand_quat(500, 7))
    assert (c[:, 0] >= 0).all()
    assert torch.equal(quat_canonical(torch.tensor([-0.6, 0.8, 0, 0])), torch.tensor([0.6, -0.8, 0, 0]))


# ---------------------------------------------------------------------------------- matrices
def test_quat_to_matrix_known_rotations_camera_to_world():
    # 90 deg about z: camera x axis (right) -> world y axis; R columns are the camera axes in the world.
    q = quat_exp(torch.tensor([0.0, 0.0, math.pi / 2], dtype=F64))
    assert torch.allclose(q, torch.tensor([math.sqrt(0.5), 0, 0, math.sqrt(0.5)], dtype=F64), atol=1e-15)
    R = quat_to_matrix(q).numpy()
    assert np.abs(R - np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]])).max() < 1e-15
    for axis, ref in ((0, rot_x), (1, rot_y), (2, rot_z)):
        for ang in (-2.5, -0.3, 0.0, 0.7, 3.0):
            r = torch.zeros(3, dtype=F64)
            r[axis] = ang
            assert np.abs(quat_to_matrix(quat_exp(r)).numpy() - ref(ang)).max() < 1e-14


def test_matrix_round_trip_random_identity_and_near_pi():
    q = rand_quat(1000, 8)
    R = quat_to_matrix(q)
    assert (torch.linalg.det(R) - 1).abs().max() < 1e-14
    assert (R @ R.transpose(-1, -2) - torch.eye(3, dtype=F64)).abs().max() < 1e-14
    q2 = matrix_to_quat(R)
    assert (q2[:, 0] >= 0).all()
    assert (q2 - quat_canonical(q)).abs().max() < 1e-12
    axes = rand_axis(200, 9)
    for ang in (0.0, 1e-9, 1e-4, math.pi - 1e-6, math.pi - 1e-9, math.pi):
        qa = quat_exp(axes * ang)
        back = matrix_to_quat(quat_to_matrix(qa))
        assert same_rotation(back, qa) < 1e-9, ang
        assert (quat_to_matrix(back) - quat_to_matrix(qa)).abs().max() < 1e-12, ang


def test_matrix_round_trip_float32():
    q = rand_quat(500, 10, torch.float32)
    back = matrix_to_quat(quat_to_matrix(q))
    assert back.dtype == torch.float32
    assert same_rotation(back, q) < 1e-5


def test_quat_rotate_matches_matrix_and_preserves_norm():
    q = rand_quat(400, 11)
    v = torch.randn(400, 3, dtype=F64, generator=torch.Generator().manual_seed(12))
    ref = (quat_to_matrix(q) @ v[..., None])[..., 0]
    out = quat_rotate(q, v)
    assert (out - ref).abs().max() < 1e-14
    assert (out.norm(dim=-1) - v.norm(dim=-1)).abs().max() < 1e-13
    # v_world = R(q) v_cam: yaw of +90 deg (about camera y, down) turns the optical axis z towards +x.
    q_yaw = quat_exp(torch.tensor([0.0, math.pi / 2, 0.0], dtype=F64))
    z_world = quat_rotate(q_yaw, torch.tensor([0.0, 0.0, 1.0], dtype=F64))
    assert torch.allclose(z_world, torch.tensor([1.0, 0.0, 0.0], dtype=F64), atol=1e-15)


# ------------------------------------------------------------------------------------ exp / log
@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-9, 1e-7, 1e-6, 2e-6, 1e-5, 1e-4, 1e-3, 0.5, 2.0, 3.0])
def test_exp_matches_closed_form(angle):
    axes = rand_axis(50, 13)
    q = quat_exp(axes * angle)
    w = torch.full((50,), math.cos(angle / 2), dtype=F64)
    v = axes * math.sin(angle / 2)
    assert (q[:, 0] - w).abs().max() < 1e-15
    assert (q[:, 1:] - v).abs().max() <= 1e-15 * max(1.0, angle)
    assert (q.norm(dim=-1) - 1).abs().max() < 1e-15


@pytest.mark.parametrize(
    "angle", [1e-12, 1e-9, 1e-7, 1e-6, 1e-5, 1e-4, 0.01, 1.0, 2.5, 3.1, math.pi - 1e-6, math.pi - 1e-9]
)
def test_log_exp_round_trip(angle):
    axes = rand_axis(100, 14)
    r = axes * angle
    back = quat_log(quat_exp(r))
    # relative accuracy on the rotation vector, even at 1e-12 rad
    assert ((back - r).norm(dim=-1) / angle).max() < 1e-9
    # and the sign of q does not matter
    back_neg = quat_log(-quat_exp(r))
    assert ((back_neg - r).norm(dim=-1) / angle).max() < 1e-9


def test_log_at_identity_and_exactly_pi():
    assert torch.equal(quat_log(quat_identity(3)), torch.zeros(3, 3, dtype=F64))
    axes = rand_axis(20, 15)
    q = quat_exp(axes * math.pi)
    r = quat_log(q)
    assert ((r.norm(dim=-1) - math.pi).abs()).max() < 1e-12
    # the axis is +-axes (pi about n and about -n are the same rotation)
    assert torch.minimum((r / math.pi - axes).norm(dim=-1), (r / math.pi + axes).norm(dim=-1)).max() < 1e-9
    assert same_rotation(quat_exp(r), q) < 1e-12


def test_exp_log_round_trip_random_quats():
    q = rand_quat(1000, 16)
    r = quat_log(q)
    assert (r.norm(dim=-1) <= math.pi + 1e-12).all()
    assert same_rotation(quat_exp(r), q) < 1e-14


def test_exp_of_large_angle_wraps():
    # 3 pi / 2 about z is -pi / 2 about z; log returns the angle in [0, pi]
    q = quat_exp(torch.tensor([0.0, 0.0, 1.5 * math.pi], dtype=F64))
    assert torch.allclose(quat_log(q), torch.tensor([0.0, 0.0, -0.5 * math.pi], dtype=F64), atol=1e-14)


def test_exp_log_float32_keep_dtype():
    r = rand_axis(100, 17).float() * 0.3
    q = quat_exp(r)
    assert q.dtype == torch.float32
    assert quat_log(q).dtype == torch.float32
    assert (quat_log(q) - r).abs().max() < 1e-6
    tiny = torch.tensor([1e-9, 0.0, 0.0])
    assert torch.allclose(quat_log(quat_exp(tiny)), tiny, rtol=1e-5, atol=0)


# -------------------------------------------------------------------------------------- slerp
def test_slerp_endpoints_midpoint_and_constant_speed():
    q0, q1 = rand_quat(50, 18), rand_quat(50, 19)
    assert (quat_slerp(q0, q1, 0.0) - q0).abs().max() < 1e-15
    assert same_rotation(quat_slerp(q0, q1, 1.0), q1) < 1e-14
    theta = quat_angle_between(q1, q0)
    ts = torch.linspace(0, 1, 11, dtype=F64)
    for t in ts:
        qt = quat_slerp(q0, q1, t)
        # angle from q0 grows linearly, angle to q1 shrinks linearly: constant angular speed on the arc
        assert (quat_angle_between(qt, q0) - t * theta).abs().max() < 1e-12
        assert (quat_angle_between(q1, qt) - (1 - t) * theta).abs().max() < 1e-12
    # midpoint between identity and exp(r) is exp(r / 2)
    r = rand_axis(50, 20) * 2.0
    mid = quat_slerp(quat_identity(50), quat_exp(r), 0.5)
    assert same_rotation(mid, quat_exp(r / 2)) < 1e-15


def test_slerp_takes_shorter_arc_and_handles_equal_inputs():
    q0, q1 = rand_quat(50, 21), rand_quat(50, 22)
    a = quat_slerp(q0, q1, 0.3)
    b = quat_slerp(q0, -q1, 0.3)
    assert same_rotation(a, b) < 1e-14
    assert (quat_angle_between(a, q0) <= 0.3 * math.pi + 1e-12).all()
    same = quat_slerp(q0, q0, torch.rand(50, dtype=F64))
    assert torch.isfinite(same).all() and (same - q0).abs().max() < 1e-15


def test_slerp_broadcasts_t():
    q0 = quat_exp(torch.tensor([0.0, 0.0, 0.0], dtype=F64))
    q1 = quat_exp(torch.tensor([0.0, 0.0, 1.2], dtype=F64))
    t = torch.tensor([0.0, 0.25, 0.5, 1.0], dtype=F64)
    out = quat_slerp(q0, q1, t)
    assert out.shape == (4, 4)
    ang = quat_log(out)[:, 2]
    assert torch.allclose(ang, 1.2 * t, atol=1e-15)
    # batched quats with one t per batch element, and a (2, 1, 4) x (1, 3, 4) grid
    qa, qb = rand_quat(6, 23).reshape(2, 3, 4), rand_quat(6, 24).reshape(2, 3, 4)
    out2 = quat_slerp(qa[:, :1], qb[:1], 0.4)
    assert out2.shape == (2, 3, 4)
    assert same_rotation(out2[1, 2], quat_slerp(qa[1, 0], qb[0, 2], 0.4)) < 1e-15


# ------------------------------------------------------------------------- distance and angle
def test_distance_sign_invariant_and_closed_form():
    a, b = rand_quat(300, 25), rand_quat(300, 26)
    d = quat_distance(a, b)
    assert torch.equal(d, quat_distance(a, -b))
    assert torch.equal(d, quat_distance(-a, b))
    assert torch.allclose(d, quat_distance(b, a))
    assert quat_distance(a, a).max() == 0 and quat_distance(a, -a).max() == 0
    assert (d <= math.sqrt(2) + 1e-12).all()
    # d(identity, rotation by theta) = ||(1 - cos(theta/2), sin(theta/2) n)|| = 2 sin(theta / 4)
    for theta in (0.0, 0.01, 1.0, 3.0, math.pi):
        q = quat_exp(torch.tensor([theta, 0.0, 0.0], dtype=F64))
        assert abs(float(quat_distance(quat_identity(), q)) - 2 * math.sin(theta / 4)) < 1e-15


@pytest.mark.parametrize("theta", [0.0, 1e-12, 1e-9, 1e-6, 1e-3, 0.5, 2.0, math.pi - 1e-6, math.pi])
def test_quat_angle(theta):
    axes = rand_axis(30, 27)
    q = quat_exp(axes * theta)
    # the small-angle branch adds 1e-30 under a square root (finite gradient at 0): angle(identity) = 2e-15
    assert (quat_angle(q) - theta).abs().max() <= max(1e-12 * theta, 3e-15)
    assert torch.equal(quat_angle(q), quat_angle(-q))


def test_quat_angle_between_is_relative_rotation_angle():
    a, b = rand_quat(200, 28), rand_quat(200, 29)
    ab = quat_angle_between(a, b)
    assert torch.allclose(ab, quat_angle_between(b, a), atol=1e-14)
    assert torch.allclose(ab, quat_angle_between(-a, b), atol=1e-14)
    # same number from the rotation matrices: cos(theta) = (trace(Ra Rb^T) - 1) / 2
    Rab = quat_to_matrix(a) @ quat_to_matrix(b).transpose(-1, -2)
    cos = ((Rab.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1)
    assert (torch.cos(ab) - cos).abs().max() < 1e-13
    # a body-frame step: b = a ⊗ exp(r) is |r| away from a
    r = rand_axis(200, 30) * 0.37
    assert (quat_angle_between(quat_mul(a, quat_exp(r)), a) - 0.37).abs().max() < 1e-14


# -------------------------------------------------------------------------- axis-angle, euler
def test_from_axis_angle_normalizes_axis():
    q = quat_from_axis_angle(torch.tensor([0.0, 0.0, 5.0], dtype=F64), math.pi / 3)
    assert torch.allclose(q, torch.tensor([math.cos(math.pi / 6), 0, 0, math.sin(math.pi / 6)], dtype=F64))
    qs = quat_from_axis_angle(torch.tensor([[2.0, 0, 0], [0, -3.0, 0]], dtype=F64), torch.tensor([0.2, 0.4]))
    assert torch.allclose(quat_log(qs), torch.tensor([[0.2, 0, 0], [0, -0.4, 0]], dtype=F64), atol=1e-7)


def test_euler_matrix_order_and_directions():
    roll, pitch, yaw = 0.3, -0.4, 1.1
    q = quat_from_euler(*(torch.tensor(a, dtype=F64) for a in (roll, pitch, yaw)))
    assert np.abs(quat_to_matrix(q).numpy() - rot_y(yaw) @ rot_x(pitch) @ rot_z(roll)).max() < 1e-14
    z = torch.tensor([0.0, 0.0, 1.0], dtype=F64)
    zero = torch.tensor(0.0, dtype=F64)
    # positive yaw pans the optical axis right (+x); positive pitch tilts it up (-y, y is down)
    assert quat_rotate(quat_from_euler(zero, zero, torch.tensor(0.2, dtype=F64)), z)[0] > 0.19
    assert quat_rotate(quat_from_euler(zero, torch.tensor(0.2, dtype=F64), zero), z)[1] < -0.19
    # positive roll turns the image x axis towards its y axis
    q_roll = quat_from_euler(torch.tensor(0.2, dtype=F64), zero, zero)
    x = quat_rotate(q_roll, torch.tensor([1.0, 0, 0], dtype=F64))
    assert x[1] > 0.19


def test_euler_round_trip():
    g = torch.Generator().manual_seed(31)
    roll = (torch.rand(500, generator=g, dtype=F64) * 2 - 1) * math.pi
    pitch = (torch.rand(500, generator=g, dtype=F64) * 2 - 1) * (math.pi / 2 - 1e-3)
    yaw = (torch.rand(500, generator=g, dtype=F64) * 2 - 1) * math.pi
    q = quat_from_euler(roll, pitch, yaw)
    assert q.shape == (500, 4)
    e = quat_to_euler(q)
    assert (e - torch.stack([roll, pitch, yaw], -1)).abs().max() < 1e-10


# ----------------------------------------------------------------------------------- broadcasting
def test_broadcasting_over_leading_dims():
    a = rand_quat(5, 32).reshape(5, 1, 4)
    b = rand_quat(3, 33).reshape(1, 3, 4)
    ab = quat_mul(a, b)
    assert ab.shape == (5, 3, 4)
    for i in range(5):
        for j in range(3):
            assert torch.equal(ab[i, j], quat_mul(a[i, 0], b[0, j]))
    v = torch.randn(7, 3, dtype=F64)
    q = rand_quat(1, 34)[0]
    assert quat_rotate(q, v).shape == (7, 3)
    assert quat_rotate(a, torch.ones(3, dtype=F64)).shape == (5, 1, 3)
    assert quat_distance(a, b).shape == (5, 3)
    assert quat_angle_between(a, b).shape == (5, 3)
    r = torch.randn(2, 4, 6, 3, dtype=F64)
    assert quat_exp(r).shape == (2, 4, 6, 4)
    assert quat_log(quat_exp(r)).shape == (2, 4, 6, 3)
    assert quat_to_matrix(quat_exp(r)).shape == (2, 4, 6, 3, 3)
    assert matrix_to_quat(quat_to_matrix(quat_exp(r))).shape == (2, 4, 6, 4)
    assert quat_angle(quat_exp(r)).shape == (2, 4, 6)


# --------------------------------------------------------------------------------------- gradients
def _gc(fn, *inputs):
    assert torch.autograd.gradcheck(fn, inputs, eps=1e-6, atol=1e-7, rtol=1e-5)


def test_gradcheck_mul_rotate_matrix():
    a = rand_quat(4, 35).requires_grad_()
    b = rand_quat(4, 36).requires_grad_()
    v = torch.randn(4, 3, dtype=F64, requires_grad=True)
    _gc(quat_mul, a, b)
    _gc(quat_rotate, a, v)
    _gc(lambda q: quat_to_matrix(quat_normalize(q)), a)


def test_gradcheck_exp_including_zero():
    r = (rand_axis(4, 37) * torch.tensor([[0.1], [1.0], [2.5], [3.0]], dtype=F64)).requires_grad_()
    _gc(quat_exp, r)
    _gc(quat_exp, torch.zeros(2, 3, dtype=F64, requires_grad=True))
    _gc(quat_exp, torch.full((1, 3), 1e-8, dtype=F64, requires_grad=True))
    # at zero the Jacobian d(x, y, z)/dr is 0.5 I and dw/dr = 0
    jac = torch.autograd.functional.jacobian(quat_exp, torch.zeros(3, dtype=F64))
    assert torch.allclose(jac, torch.cat([torch.zeros(1, 3), 0.5 * torch.eye(3)]).to(F64))


def test_gradcheck_log_slerp_angle_between():
    q = rand_quat(4, 38).requires_grad_()
    _gc(quat_log, q)
    q0 = rand_quat(3, 39).requires_grad_()
    q1 = rand_quat(3, 40).requires_grad_()
    t = torch.tensor([0.2, 0.5, 0.9], dtype=F64, requires_grad=True)
    _gc(quat_slerp, q0, q1, t)
    _gc(quat_angle_between, q0, q1)  # random pairs: far from 0
    _gc(quat_angle, q0)


def test_gradients_finite_at_identity():
    q = quat_identity(2).requires_grad_()
    for fn in (
        quat_log,
        quat_angle,
        lambda x: quat_slerp(x, x.detach(), 0.5),
        lambda x: quat_angle_between(x, quat_identity(2)),
    ):
        (g,) = torch.autograd.grad(fn(q).sum(), q)
        assert torch.isfinite(g).all()
    # the log of a near-identity quaternion has gradient ~2 on the vector part
    q = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=F64, requires_grad=True)
    jac = torch.autograd.functional.jacobian(quat_log, q)
    assert torch.allclose(jac[:, 1:], 2 * torch.eye(3, dtype=F64))


def test_broadcast_shapes_follows_torchs_rules():
    import pytest
    import torch

    from fwstab.geometry.quaternion import broadcast_shapes

    for shapes in [((3, 1), (1, 4)), ((), (2, 3)), ((5, 1, 7), (6, 1)), (torch.Size([2]), (2,))]:
        assert broadcast_shapes(*shapes) == torch.broadcast_shapes(*shapes)
    with pytest.raises(ValueError):
        broadcast_shapes((2,), (3,))

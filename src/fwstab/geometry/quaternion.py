"""Unit quaternions and rotations as pure torch functions.

Conventions (SPEC 2):

- a quaternion is a tensor ``(..., 4)`` ordered ``(w, x, y, z)``, Hamilton product, as kornia;
- ``q`` is the orientation of the camera in the world: ``v_world = R(q) v_cam``;
- a rotation vector ``r`` (``(..., 3)``) is axis * angle in radians; ``quat_exp(r)`` is the rotation by
  ``|r|`` about ``r / |r|``;
- body-frame angular velocity ``ω`` integrates as ``dq/dt = 0.5 q ⊗ (0, ω)``, i.e. over a step ``dt`` with
  constant ``ω``: ``q(t + dt) = q(t) ⊗ quat_exp(ω dt)``.

Every function broadcasts over leading dimensions, keeps the input dtype (use float64 for integration and
ground truth), and is differentiable (the small-angle branches use Taylor series so gradients stay finite
at the identity).
"""

from __future__ import annotations

import numpy as np
import torch
from kornia.geometry import conversions as _kc

Tensor = torch.Tensor

_SMALL = 1e-6


def broadcast_shapes(*shapes: tuple[int, ...] | torch.Size) -> torch.Size:
    """The broadcast of ``shapes`` (numpy's rules, as :func:`torch.broadcast_shapes`), without torch's version's
    first-call import of its symbolic-shape machinery (sympy: ~0.45 s of a process's start)."""
    return torch.Size(np.broadcast_shapes(*(tuple(s) for s in shapes)))


def quat_identity(*shape: int, dtype: torch.dtype = torch.float64, device=None) -> Tensor:
    """Identity quaternions of shape ``(*shape, 4)``."""
    q = torch.zeros(*shape, 4, dtype=dtype, device=device)
    q[..., 0] = 1.0
    return q


def quat_normalize(q: Tensor, eps: float = 1e-12) -> Tensor:
    """Scale to unit norm."""
    return q / q.norm(dim=-1, keepdim=True).clamp_min(eps)


def quat_canonical(q: Tensor) -> Tensor:
    """The same rotation with ``w >= 0`` (``q`` and ``-q`` are the same rotation)."""
    return torch.where(q[..., :1] < 0, -q, q)


def quat_conj(q: Tensor) -> Tensor:
    """Conjugate ``(w, -x, -y, -z)``; the inverse of a unit quaternion."""
    return torch.cat([q[..., :1], -q[..., 1:]], dim=-1)


quat_inv = quat_conj


def quat_mul(a: Tensor, b: Tensor) -> Tensor:
    """Hamilton product ``a ⊗ b`` (apply ``b`` first, then ``a``: ``R(a ⊗ b) = R(a) R(b)``)."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        dim=-1,
    )


def quat_rotate(q: Tensor, v: Tensor) -> Tensor:
    """Rotate vectors ``v`` (``(..., 3)``) by ``q``: ``R(q) v``."""
    u, v = torch.broadcast_tensors(q[..., 1:], v)
    t = 2.0 * torch.linalg.cross(u, v, dim=-1)
    return v + q[..., :1] * t + torch.linalg.cross(u, t, dim=-1)


def quat_to_matrix(q: Tensor) -> Tensor:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions (kornia, ``(w, x, y, z)``)."""
    return _kc.quaternion_to_rotation_matrix(q)


def matrix_to_quat(R: Tensor) -> Tensor:
    """Unit quaternions (``w >= 0``) of rotation matrices ``(..., 3, 3)`` (kornia)."""
    eps = 1e-12 if R.dtype == torch.float64 else 1e-7
    return quat_canonical(quat_normalize(_kc.rotation_matrix_to_quaternion(R, eps=eps)))


def _sinc_half(angle: Tensor) -> Tensor:
    """``sin(angle / 2) / angle``, finite (with finite gradient) at 0."""
    small = angle.abs() < 1e-4
    safe = torch.where(small, torch.ones_like(angle), angle)
    return torch.where(small, 0.5 - angle * angle / 48.0, torch.sin(0.5 * safe) / safe)


def quat_exp(rotvec: Tensor) -> Tensor:
    """Quaternion of a rotation vector (axis * angle, rad): the exponential map."""
    sq = (rotvec * rotvec).sum(-1, keepdim=True)
    small = sq < _SMALL**2
    angle = torch.sqrt(torch.where(small, torch.ones_like(sq), sq))
    angle = torch.where(small, torch.zeros_like(angle), angle)
    # Taylor for tiny angles uses sq directly so gradients at 0 are exact.
    w = torch.where(small, 1.0 - sq / 8.0, torch.cos(0.5 * angle))
    s = torch.where(small, 0.5 - sq / 48.0, _sinc_half(angle))
    return torch.cat([w, rotvec * s], dim=-1)


def quat_log(q: Tensor) -> Tensor:
    """Rotation vector (axis * angle, angle in [0, pi]) of a unit quaternion: the logarithm map."""
    q = quat_canonical(q)
    w = q[..., :1]
    v = q[..., 1:]
    sq = (v * v).sum(-1, keepdim=True)
    small = sq < _SMALL**2
    n = torch.sqrt(torch.where(small, torch.ones_like(sq), sq))
    angle = 2.0 * torch.atan2(n, w)
    scale = torch.where(small, 2.0 / w.clamp_min(1e-12) * (1.0 - sq / (3.0 * w * w)), angle / n)
    return v * scale


def quat_angle(q: Tensor) -> Tensor:
    """Rotation angle ``2 acos(|w|)`` in [0, pi] (computed as ``2 atan2(|v|, |w|)`` for stability)."""
    v = q[..., 1:]
    sq = (v * v).sum(-1)
    small = sq < _SMALL**2
    n = torch.sqrt(torch.where(small, torch.ones_like(sq), sq))
    w = q[..., 0].abs()
    return torch.where(small, 2.0 * torch.sqrt(sq + 1e-30) / w.clamp_min(1e-12), 2.0 * torch.atan2(n, w))


def quat_distance(a: Tensor, b: Tensor) -> Tensor:
    """SPEC 6 quaternion distance ``min(||a - b||, ||a + b||)`` (sign-invariant)."""
    return torch.minimum((a - b).norm(dim=-1), (a + b).norm(dim=-1))


def quat_angle_between(a: Tensor, b: Tensor) -> Tensor:
    """Angle in rad of the rotation taking ``b`` to ``a`` (``angle(a ⊗ b^-1)``)."""
    return quat_angle(quat_mul(a, quat_conj(b)))


def quat_mean(q: Tensor) -> Tensor:
    """Chordal mean ``(4,)`` of nearby unit quaternions ``(N, 4)`` (signs aligned to the first, renormalised)."""
    s = torch.where((q * q[:1]).sum(-1, keepdim=True) < 0, -q, q).sum(0)
    return s / s.norm()


def quat_slerp(q0: Tensor, q1: Tensor, t: Tensor | float) -> Tensor:
    """Spherical linear interpolation along the shorter arc; ``t`` broadcasts as ``(...,)``.

    ``t = 0`` gives ``q0``, ``t = 1`` gives ``q1`` (up to sign). Computed as
    ``q0 ⊗ exp(t log(q0^-1 ⊗ q1))``, exact for every angle and differentiable.
    """
    t = torch.as_tensor(t, dtype=q0.dtype, device=q0.device)
    rel = quat_canonical(quat_mul(quat_conj(q0), q1))
    return quat_mul(q0, quat_exp(quat_log(rel) * t.unsqueeze(-1)))


def quat_from_axis_angle(axis: Tensor, angle: Tensor | float) -> Tensor:
    """Rotation by ``angle`` (rad) about ``axis`` (normalized here)."""
    axis = axis / axis.norm(dim=-1, keepdim=True)
    angle = torch.as_tensor(angle, dtype=axis.dtype, device=axis.device)
    return quat_exp(axis * angle.unsqueeze(-1))


def quat_from_euler(roll: Tensor, pitch: Tensor, yaw: Tensor) -> Tensor:
    """Camera orientation from angles about the camera axes, applied as ``R = Ry(yaw) Rx(pitch) Rz(roll)``.

    Right-handed rotations about the camera axes (x right, y down, z forward): positive yaw (about y) pans
    the optical axis to the right, positive pitch (about x) tilts it up, positive roll (about z) turns the
    image's x axis towards its y axis. Roll is applied first, then pitch, then yaw, as a gimbal would.
    """
    ex = torch.zeros(*broadcast_shapes(roll.shape, pitch.shape, yaw.shape), 3, dtype=roll.dtype)
    qx = quat_exp(ex + torch.stack([pitch, torch.zeros_like(pitch), torch.zeros_like(pitch)], -1))
    qy = quat_exp(ex + torch.stack([torch.zeros_like(yaw), yaw, torch.zeros_like(yaw)], -1))
    qz = quat_exp(ex + torch.stack([torch.zeros_like(roll), torch.zeros_like(roll), roll], -1))
    return quat_mul(qy, quat_mul(qx, qz))


def quat_to_euler(q: Tensor) -> Tensor:
    """Inverse of :func:`quat_from_euler`: ``(..., 3)`` as ``(roll, pitch, yaw)`` in rad."""
    R = quat_to_matrix(q)
    # R = Ry Rx Rz: R[1,2] = -sin(pitch); R[0,2] = sin(yaw) cos(pitch); R[2,2] = cos(yaw) cos(pitch);
    # R[1,0] = cos(pitch) sin(roll); R[1,1] = cos(pitch) cos(roll)
    pitch = torch.asin((-R[..., 1, 2]).clamp(-1.0, 1.0))
    yaw = torch.atan2(R[..., 0, 2], R[..., 2, 2])
    roll = torch.atan2(R[..., 1, 0], R[..., 1, 1])
    return torch.stack([roll, pitch, yaw], dim=-1)

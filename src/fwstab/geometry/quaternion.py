"""Unit quaternions and rotations, one implementation for numpy arrays and torch tensors.

Conventions (SPEC 2):

- a quaternion is an array ``(..., 4)`` ordered ``(w, x, y, z)``, Hamilton product, as kornia;
- ``q`` is the orientation of the camera in the world: ``v_world = R(q) v_cam``;
- a rotation vector ``r`` (``(..., 3)``) is axis * angle in radians; ``quat_exp(r)`` is the rotation by
  ``|r|`` about ``r / |r|``;
- body-frame angular velocity ``ω`` integrates as ``dq/dt = 0.5 q ⊗ (0, ω)``, i.e. over a step ``dt`` with
  constant ``ω``: ``q(t + dt) = q(t) ⊗ quat_exp(ω dt)``.

Every function takes numpy arrays (the stabilize path, torch never imported) or torch tensors (training) and
returns the same kind (:mod:`fwstab.geometry.xp`), broadcasts over leading dimensions, keeps the input dtype
(use float64 for integration and ground truth), and is differentiable on tensors (the small-angle branches use
Taylor series so gradients stay finite at the identity). On tensors :func:`quat_to_matrix` and
:func:`matrix_to_quat` are kornia's; on arrays the same formulas in numpy. The numpy-only module for paths and
rotation vectors is :mod:`fwstab.geometry.rotations`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from fwstab.geometry import xp

if TYPE_CHECKING:
    import torch

Tensor = Any  # a numpy array or a torch tensor

_SMALL = 1e-6


def broadcast_shapes(*shapes: tuple[int, ...] | torch.Size) -> tuple[int, ...]:
    """The broadcast of ``shapes`` (numpy's rules, as :func:`torch.broadcast_shapes`), without torch's version's
    first-call import of its symbolic-shape machinery (sympy: ~0.45 s of a process's start)."""
    return tuple(np.broadcast_shapes(*(tuple(s) for s in shapes)))


def quat_identity(*shape: int, dtype: torch.dtype | None = None, device=None) -> torch.Tensor:
    """Identity quaternions of shape ``(*shape, 4)`` (a tensor, default float64)."""
    import torch

    q = torch.zeros(*shape, 4, dtype=torch.float64 if dtype is None else dtype, device=device)
    q[..., 0] = 1.0
    return q


def quat_normalize(q: Tensor, eps: float = 1e-12) -> Tensor:
    """Scale to unit norm."""
    return q / xp.clip(xp.norm(q, axis=-1, keepdims=True), lo=eps)


def quat_canonical(q: Tensor) -> Tensor:
    """The same rotation with ``w >= 0`` (``q`` and ``-q`` are the same rotation)."""
    return xp.namespace(q).where(q[..., :1] < 0, -q, q)


def quat_conj(q: Tensor) -> Tensor:
    """Conjugate ``(w, -x, -y, -z)``; the inverse of a unit quaternion."""
    return xp.cat([q[..., :1], -q[..., 1:]], axis=-1)


quat_inv = quat_conj


def quat_mul(a: Tensor, b: Tensor) -> Tensor:
    """Hamilton product ``a ⊗ b`` (apply ``b`` first, then ``a``: ``R(a ⊗ b) = R(a) R(b)``)."""
    aw, ax, ay, az = (a[..., i] for i in range(4))
    bw, bx, by, bz = (b[..., i] for i in range(4))
    return xp.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_rotate(q: Tensor, v: Tensor) -> Tensor:
    """Rotate vectors ``v`` (``(..., 3)``) by ``q``: ``R(q) v``."""
    if xp.is_torch(q, v):
        import torch

        u, v = torch.broadcast_tensors(q[..., 1:], v)
        t = 2.0 * torch.linalg.cross(u, v, dim=-1)
        return v + q[..., :1] * t + torch.linalg.cross(u, t, dim=-1)
    u, v = np.broadcast_arrays(q[..., 1:], v)
    t = 2.0 * np.cross(u, v)
    return v + q[..., :1] * t + np.cross(u, t)


def quat_to_matrix(q: Tensor) -> Tensor:
    """Rotation matrices ``(..., 3, 3)`` of quaternions (normalised first; kornia's formula, ``(w, x, y, z)``)."""
    if xp.is_torch(q):
        from kornia.geometry import conversions

        return conversions.quaternion_to_rotation_matrix(q)
    norm = np.sqrt(np.sum(q * q, axis=-1, keepdims=True))  # kornia's normalize_quaternion, eps 1e-12
    nonzero = norm != 0.0
    safe = np.where(nonzero, norm, 1.0)
    q = np.where(nonzero, q / np.where(safe < 1e-12, 1e-12, safe), q / 1e-12)
    w, x, y, z = (q[..., i] for i in range(4))
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    m = (1.0 - (tyy + tzz), txy - twz, txz + twy)
    m += (txy + twz, 1.0 - (txx + tzz), tyz - twx)
    m += (txz - twy, tyz + twx, 1.0 - (txx + tyy))
    return np.stack(m, axis=-1).reshape(*q.shape[:-1], 3, 3)


def matrix_to_quat(R: Tensor) -> Tensor:
    """Unit quaternions (``w >= 0``) of rotation matrices ``(..., 3, 3)`` (kornia's formula)."""
    eps = 1e-12 if str(R.dtype) in ("torch.float64", "float64") else 1e-7
    if xp.is_torch(R):
        from kornia.geometry import conversions

        q = conversions.rotation_matrix_to_quaternion(R, eps=eps)
    else:
        q = _matrix_to_quat_np(np.asarray(R), eps)
    return quat_canonical(quat_normalize(q))


def _matrix_to_quat_np(R: np.ndarray, eps: float) -> np.ndarray:
    """kornia's ``rotation_matrix_to_quaternion`` in numpy (the same operations)."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = np.split(R.reshape(*R.shape[:-2], 9), 9, axis=-1)
    tiny = np.finfo(R.dtype).tiny
    trace = m00 + m11 + m22

    def sq2(r: np.ndarray) -> np.ndarray:
        ok = r > eps
        out = np.where(ok, np.sqrt(np.where(ok, r, 1.0)) * 2.0, 2.0 * eps**0.5)
        return np.where(np.isnan(r), r, out)

    def div(n: np.ndarray, d: np.ndarray) -> np.ndarray:
        return n / np.maximum(d, tiny)

    def quat(*c: np.ndarray) -> np.ndarray:
        return np.concatenate(c, axis=-1)

    s = sq2(trace + 1.0)
    q_t = quat(0.25 * s, div(m21 - m12, s), div(m02 - m20, s), div(m10 - m01, s))
    s = sq2(1.0 + m00 - m11 - m22)
    q_1 = quat(div(m21 - m12, s), 0.25 * s, div(m01 + m10, s), div(m02 + m20, s))
    s = sq2(1.0 + m11 - m00 - m22)
    q_2 = quat(div(m02 - m20, s), div(m01 + m10, s), 0.25 * s, div(m12 + m21, s))
    s = sq2(1.0 + m22 - m00 - m11)
    q_3 = quat(div(m10 - m01, s), div(m02 + m20, s), div(m12 + m21, s), 0.25 * s)
    where_2 = np.where(m11 > m22, q_2, q_3)
    where_1 = np.where((m00 > m11) & (m00 > m22), q_1, where_2)
    return np.where(trace > 0.0, q_t, where_1)


def _sum_sq(v: Tensor) -> Tensor:
    """``|v|²`` along the last axis, kept as a trailing axis of 1."""
    return xp.namespace(v).sum(v * v, axis=-1, keepdims=True)


def _sinc_half(angle: Tensor) -> Tensor:
    """``sin(angle / 2) / angle``, finite (with finite gradient) at 0."""
    ns = xp.namespace(angle)
    small = ns.abs(angle) < 1e-4
    safe = ns.where(small, ns.ones_like(angle), angle)
    return ns.where(small, 0.5 - angle * angle / 48.0, ns.sin(0.5 * safe) / safe)


def quat_exp(rotvec: Tensor) -> Tensor:
    """Quaternion of a rotation vector (axis * angle, rad): the exponential map."""
    ns = xp.namespace(rotvec)
    sq = _sum_sq(rotvec)
    small = sq < _SMALL**2
    angle = ns.sqrt(ns.where(small, ns.ones_like(sq), sq))
    angle = ns.where(small, ns.zeros_like(angle), angle)
    # Taylor for tiny angles uses sq directly so gradients at 0 are exact.
    w = ns.where(small, 1.0 - sq / 8.0, ns.cos(0.5 * angle))
    s = ns.where(small, 0.5 - sq / 48.0, _sinc_half(angle))
    return xp.cat([w, rotvec * s], axis=-1)


def quat_log(q: Tensor) -> Tensor:
    """Rotation vector (axis * angle, angle in [0, pi]) of a unit quaternion: the logarithm map."""
    ns = xp.namespace(q)
    q = quat_canonical(q)
    w = q[..., :1]
    v = q[..., 1:]
    sq = _sum_sq(v)
    small = sq < _SMALL**2
    n = ns.sqrt(ns.where(small, ns.ones_like(sq), sq))
    angle = 2.0 * ns.atan2(n, w)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = ns.where(small, 2.0 / xp.clip(w, lo=1e-12) * (1.0 - sq / (3.0 * w * w)), angle / n)
    return v * scale


def quat_angle(q: Tensor) -> Tensor:
    """Rotation angle ``2 acos(|w|)`` in [0, pi] (computed as ``2 atan2(|v|, |w|)`` for stability)."""
    ns = xp.namespace(q)
    v = q[..., 1:]
    sq = _sum_sq(v)[..., 0]
    small = sq < _SMALL**2
    n = ns.sqrt(ns.where(small, ns.ones_like(sq), sq))
    w = ns.abs(q[..., 0])
    return ns.where(small, 2.0 * ns.sqrt(sq + 1e-30) / xp.clip(w, lo=1e-12), 2.0 * ns.atan2(n, w))


def quat_distance(a: Tensor, b: Tensor) -> Tensor:
    """SPEC 6 quaternion distance ``min(||a - b||, ||a + b||)`` (sign-invariant)."""
    return xp.namespace(a, b).minimum(xp.norm(a - b, axis=-1), xp.norm(a + b, axis=-1))


def quat_angle_between(a: Tensor, b: Tensor) -> Tensor:
    """Angle in rad of the rotation taking ``b`` to ``a`` (``angle(a ⊗ b^-1)``)."""
    return quat_angle(quat_mul(a, quat_conj(b)))


def quat_mean(q: Tensor) -> Tensor:
    """Chordal mean ``(4,)`` of nearby unit quaternions ``(N, 4)`` (signs aligned to the first, renormalised)."""
    ns = xp.namespace(q)
    s = ns.sum(ns.where(_sum_dot(q, q[:1]) < 0, -q, q), axis=0)
    return s / xp.norm(s, axis=-1)


def _sum_dot(a: Tensor, b: Tensor) -> Tensor:
    return xp.namespace(a, b).sum(a * b, axis=-1, keepdims=True)


def quat_slerp(q0: Tensor, q1: Tensor, t: Tensor | float) -> Tensor:
    """Spherical linear interpolation along the shorter arc; ``t`` broadcasts as ``(...,)``.

    ``t = 0`` gives ``q0``, ``t = 1`` gives ``q1`` (up to sign). Computed as
    ``q0 ⊗ exp(t log(q0^-1 ⊗ q1))``, exact for every angle and differentiable.
    """
    t = xp.as_float(t, q0)
    rel = quat_canonical(quat_mul(quat_conj(q0), q1))
    return quat_mul(q0, quat_exp(quat_log(rel) * t[..., None]))


def quat_from_axis_angle(axis: Tensor, angle: Tensor | float) -> Tensor:
    """Rotation by ``angle`` (rad) about ``axis`` (normalized here)."""
    axis = axis / xp.norm(axis, axis=-1, keepdims=True)
    angle = xp.as_float(angle, axis)
    return quat_exp(axis * angle[..., None])


def quat_from_euler(roll: Tensor, pitch: Tensor, yaw: Tensor) -> Tensor:
    """Camera orientation from angles about the camera axes, applied as ``R = Ry(yaw) Rx(pitch) Rz(roll)``.

    Right-handed rotations about the camera axes (x right, y down, z forward): positive yaw (about y) pans
    the optical axis to the right, positive pitch (about x) tilts it up, positive roll (about z) turns the
    image's x axis towards its y axis. Roll is applied first, then pitch, then yaw, as a gimbal would.
    """
    ns = xp.namespace(roll, pitch, yaw)
    ex = ns.zeros((*broadcast_shapes(roll.shape, pitch.shape, yaw.shape), 3), dtype=roll.dtype)
    z = ns.zeros_like
    qx = quat_exp(ex + xp.stack([pitch, z(pitch), z(pitch)], -1))
    qy = quat_exp(ex + xp.stack([z(yaw), yaw, z(yaw)], -1))
    qz = quat_exp(ex + xp.stack([z(roll), z(roll), roll], -1))
    return quat_mul(qy, quat_mul(qx, qz))


def quat_to_euler(q: Tensor) -> Tensor:
    """Inverse of :func:`quat_from_euler`: ``(..., 3)`` as ``(roll, pitch, yaw)`` in rad."""
    ns = xp.namespace(q)
    R = quat_to_matrix(q)
    # R = Ry Rx Rz: R[1,2] = -sin(pitch); R[0,2] = sin(yaw) cos(pitch); R[2,2] = cos(yaw) cos(pitch);
    # R[1,0] = cos(pitch) sin(roll); R[1,1] = cos(pitch) cos(roll)
    pitch = ns.asin(xp.clip(-R[..., 1, 2], -1.0, 1.0))
    yaw = ns.atan2(R[..., 0, 2], R[..., 2, 2])
    roll = ns.atan2(R[..., 1, 0], R[..., 1, 1])
    return xp.stack([roll, pitch, yaw], axis=-1)

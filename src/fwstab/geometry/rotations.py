"""Rotations in numpy (float64): unit quaternions ``(w, x, y, z)`` and rotation vectors, broadcasting over
leading dimensions; the torch counterparts (autograd, batches on a device) are :mod:`fwstab.geometry.quaternion`.

Conventions (SPEC 2): ``q`` is camera-to-world, ``v_world = R(q) v_cam``; ``a ⊗ b`` applies ``b`` first; a
rotation vector is axis * angle (rad); angles are in ``[0, pi]``. A *path* is ``(N, 4)`` along time (axis 0):
:func:`sign_continuous` makes consecutive quaternions' dot products non-negative (``q`` and ``-q`` are the same
rotation), :func:`body_rates` / :func:`angular_speed` differentiate it.
"""

from __future__ import annotations

import numpy as np


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of ``(..., 4)`` arrays (broadcasting)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def qconj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([q[..., :1], -q[..., 1:]], axis=-1)


def qexp(r: np.ndarray) -> np.ndarray:
    """Quaternion of rotation vectors ``(..., 3)`` (axis * angle, rad)."""
    r = np.asarray(r, dtype=np.float64)
    a = np.linalg.norm(r, axis=-1, keepdims=True)
    small = a < 1e-8
    s = np.where(small, 0.5 - a * a / 48.0, np.sin(0.5 * a) / np.where(small, 1.0, a))
    return np.concatenate([np.cos(0.5 * a), r * s], axis=-1)


def qlog(q: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` (angle in [0, pi]) of unit quaternions."""
    q = np.asarray(q, dtype=np.float64)
    q = np.where(q[..., :1] < 0, -q, q)
    n = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    ang = 2.0 * np.arctan2(n, q[..., :1])
    small = n < 1e-12
    scale = np.where(small, 2.0 / np.maximum(q[..., :1], 1e-300), ang / np.where(small, 1.0, n))
    return q[..., 1:] * scale


def qangle(q: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, [0, pi]) of unit quaternions ``(..., 4)``."""
    q = np.asarray(q, dtype=np.float64)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1), np.abs(q[..., 0]))


def qangle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) of the rotation taking ``b`` to ``a``."""
    return qangle(qmul(qconj(b), a))


def sign_continuous(q: np.ndarray) -> np.ndarray:
    """Flip signs so consecutive quaternions (along axis 0) have a non-negative dot product."""
    q = np.array(q, dtype=np.float64, copy=True)
    if len(q) < 2:
        return q
    d = np.einsum("...i,...i->...", q[1:], q[:-1])
    flips = np.concatenate([np.zeros((1, *d.shape[1:]), bool), d < 0], axis=0)
    parity = np.cumsum(flips, axis=0) % 2 == 1
    q[parity] *= -1.0
    return q


class SignCarry:
    """Sign continuity across chunks of a path: each chunk already sign-continuous, flipped whole when its first
    row turns against the last row before it, so the chunks' concatenation equals :func:`sign_continuous` of
    the whole (for a :class:`PathStream`)."""

    def __init__(self) -> None:
        self.last: np.ndarray | None = None

    def __call__(self, q: np.ndarray) -> np.ndarray:
        if len(q) and self.last is not None and float(np.dot(q[0], self.last)) < 0:
            q = -q
        if len(q):
            self.last = q[-1]
        return q


def relative_to_real(q_real: np.ndarray, q_virtual: np.ndarray) -> np.ndarray:
    """Per-frame correction ``Δ = q_real^-1 ⊗ q_virtual`` (``w >= 0``): the virtual camera in the real
    camera's frame (identity = no correction), what the network head predicts and what the warp needs when
    the real camera is taken as the reference (``q_rows`` relative to the frame's mid row)."""
    d = qmul(qconj(q_real), q_virtual)
    return np.where(d[..., :1] < 0, -d, d)


def angular_speed(t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Angular speed ``(N,)`` (rad/s) of a path: ``angle(q_{k-1}^-1 ⊗ q_k) / Δt_k``, with ``speed_0 =
    speed_1`` (one sample: 0)."""
    if len(q) < 2:
        return np.zeros(len(q))
    v = qangle(qmul(qconj(q[:-1]), q[1:])) / np.diff(t)
    return np.concatenate([v[:1], v])


def body_rates(t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Body-frame angular velocity ``(N-1, 3)`` (rad/s) between consecutive samples."""
    return qlog(qmul(qconj(q[:-1]), q[1:])) / np.diff(t)[:, None]


def qmatrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)`` (``v_world = R v_cam``)."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def right_jacobian_inv(r: np.ndarray) -> np.ndarray:
    """Inverse right Jacobian of SO(3) at rotation vectors ``r (m, 3)``: ``log(exp(r) exp(d)) ≈ r + J_r^-1 d``."""
    th = np.linalg.norm(r, axis=-1)[:, None, None]
    K = np.zeros((len(r), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -r[:, 2], r[:, 1], -r[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = r[:, 2], -r[:, 1], r[:, 0]
    small = th < 1e-6
    ts = np.where(small, 1.0, th)
    c = np.where(small, 1.0 / 12.0, 1.0 / ts**2 - (1 + np.cos(ts)) / (2 * ts * np.sin(ts)))
    return np.eye(3)[None] + 0.5 * K + c * (K @ K)

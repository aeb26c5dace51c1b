"""Horizon lock: a post-step on any IMU method's virtual path (``horizon_lock=0..1``, ``pitch_lock=0..1`` of
``conf/stabilize.yaml``, applied by :func:`fwstab.stabilize.api.stabilize_source` after ``plan``).

Per frame, gravity in the real camera (:func:`fwstab.imu.gravity.gravity_in_camera`, VQF on the gyro and the
accelerometer) is moved into the plan's world by the real camera's mid-row orientation and seen from the
virtual camera, ``g_v = R(q_v)^T R(q_real) g_cam``. Its roll ``φ = atan2(g_x, g_y)`` about the optical axis is
removed by ``horizon_lock`` times: ``q_v ← q_v ⊗ exp(-horizon_lock φ e_z)`` (1 = a level horizon, 0.5 = half
the roll left); then, with ``pitch_lock``, the optical axis' elevation ``θ`` likewise about the camera x axis,
``q_v ← q_v ⊗ exp(pitch_lock θ e_x)``. The correction changes the crop the path needs: the shared adaptive
zoom runs after it. ``method=optimal`` levels its own path instead (:attr:`Method.levels_itself`): the levelled
follow path becomes a strongly weighted target of its roll (pitch) axis, below the crop budget.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.rotations import qconj, qexp, qmul, sign_continuous
from fwstab.imu.gravity import gravity_in_camera, roll_pitch_to_gravity
from fwstab.methods.contract import Method, PlanContext, WarpPlan


def check_lock(method: object, horizon_lock: float, pitch_lock: float) -> None:
    """One error line for a lock outside [0, 1], or a lock asked of a method without an IMU."""
    for name, v in (("horizon_lock", horizon_lock), ("pitch_lock", pitch_lock)):
        if not 0.0 <= float(v) <= 1.0:
            raise InputError(None, f"{name} must be in [0, 1], got {v}")
    if (horizon_lock > 0 or pitch_lock > 0) and not (isinstance(method, Method) and method.uses_imu):
        name = getattr(method, "name", type(method).__name__)
        raise InputError(
            None, f"horizon_lock / pitch_lock need an IMU (gravity from the accelerometer): method {name} has none"
        )


def _rotate(q: np.ndarray, v: np.ndarray, inverse: bool = False) -> np.ndarray:
    """``R(q) v`` (or ``R(q)^T v``) for ``(N, 4)``, ``(N, 3)``."""
    qq = qconj(q) if inverse else q
    p = np.concatenate([np.zeros((len(v), 1)), v], axis=1)
    return qmul(qmul(qq, p), qconj(qq))[:, 1:]


def mid_row_real(q_rows: np.ndarray, rows: np.ndarray, height: int) -> np.ndarray:
    """The real camera at the mid row ``(H - 1) / 2`` from the per-row orientations ``q_rows (N, R, 4)`` at
    ``rows (R,)`` (linear blend of the two neighbours, renormalised)."""
    y = (height - 1) / 2.0
    if q_rows.shape[1] == 1:
        return q_rows[:, 0]
    k = int(np.clip(np.searchsorted(rows, y) - 1, 0, len(rows) - 2))
    a = (y - rows[k]) / max(rows[k + 1] - rows[k], 1e-12)
    q0, q1 = q_rows[:, k], q_rows[:, k + 1]
    q1 = np.where(np.sum(q0 * q1, -1, keepdims=True) < 0, -q1, q1)
    q = (1 - a) * q0 + a * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def level_path(q_virtual: np.ndarray, g_world: np.ndarray, horizon_lock: float, pitch_lock: float = 0.0) -> np.ndarray:
    """``q_virtual (N, 4)`` with ``horizon_lock`` of its roll (and ``pitch_lock`` of its elevation) relative
    to the gravity directions ``g_world (N, 3)`` (the plan's world frame) removed (module docstring)."""
    q = np.asarray(q_virtual, dtype=np.float64)
    if horizon_lock > 0:
        roll, _ = roll_pitch_to_gravity(_rotate(q, g_world, inverse=True))
        q = qmul(q, qexp(np.outer(-float(horizon_lock) * roll, [0.0, 0.0, 1.0])))
    if pitch_lock > 0:
        g = _rotate(q, g_world, inverse=True)
        pitch = np.arctan2(g[:, 2], g[:, 1])
        q = qmul(q, qexp(np.outer(float(pitch_lock) * pitch, [1.0, 0.0, 0.0])))
    return sign_continuous(q)


def gravity_camera(ctx: PlanContext, t: np.ndarray) -> np.ndarray:
    """``(N, 3)`` gravity (down) in the real camera at the mid-row times ``t``, from ``ctx.source``'s gyro +
    accelerometer (VQF: causal, so computing it for all frames at once equals computing it as they come)."""
    src = ctx.source
    if src.imu is None:
        raise InputError(None, "horizon_lock needs an IMU log, and the input has none")
    return gravity_in_camera(src.imu, np.asarray(t, dtype=np.float64) - float(src.time_offset))


def gravity_world(ctx: PlanContext, t: np.ndarray, q_mid: np.ndarray, g_cam: np.ndarray | None = None) -> np.ndarray:
    """``(N, 3)`` gravity (down) at the mid-row times ``t`` in the world frame of the real mid-row cameras
    ``q_mid (N, 4)`` (the plan's); ``g_cam``: :func:`gravity_camera` at ``t`` when already known."""
    g_cam = gravity_camera(ctx, t) if g_cam is None else g_cam
    return _rotate(np.asarray(q_mid, dtype=np.float64), g_cam)


def plan_levelled(method: Method, ctx: PlanContext, horizon_lock: float, pitch_lock: float = 0.0) -> WarpPlan:
    """``method``'s plan with the lock: inside ``plan`` for a method that :attr:`~Method.levels_itself`
    (``method=optimal``: the crop budget first, then the level), else as the post-step :func:`lock_horizon`."""
    if method.levels_itself:
        return method.plan(replace(ctx, horizon_lock=float(horizon_lock), pitch_lock=float(pitch_lock)))
    return lock_horizon(method.plan(ctx), ctx, horizon_lock, pitch_lock)


def lock_horizon(
    plan: WarpPlan, ctx: PlanContext, horizon_lock: float, pitch_lock: float = 0.0, g_cam: np.ndarray | None = None
) -> WarpPlan:
    """``plan`` with its virtual camera levelled against gravity from ``ctx.source``'s IMU (``g_cam``: its
    :func:`gravity_camera` at ``plan.t`` when already known)."""
    if horizon_lock <= 0 and pitch_lock <= 0:
        return plan
    q_mid = mid_row_real(
        np.asarray(plan.q_rows, dtype=np.float64), np.asarray(ctx.rows, float), ctx.source.camera.height
    )
    g_world = gravity_world(ctx, np.asarray(plan.t), q_mid, g_cam)
    out = plan.with_virtual(level_path(plan.q_virtual, g_world, horizon_lock, pitch_lock))
    if plan.q_fallback is None:
        return out
    return replace(out, q_fallback=level_path(plan.q_fallback, g_world, horizon_lock, pitch_lock))

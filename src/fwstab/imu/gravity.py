"""Gravity from the gyro and the accelerometer, for the horizon lock (SPEC 5.1: "optional accelerometer fusion
for gravity/horizon").

The fusion is VQF (Laidig & Seel 2023, the ``vqf`` package): a gyro-driven orientation corrected slowly
towards the accelerometer's specific force (time constant ``tau_acc`` seconds), with its own gyro-bias
estimate. Only its inclination is used (no magnetometer: the heading is free).

Conventions: ``imu`` in camera axes (SPEC 2: x right, y down, z forward), accelerometer = specific force in
m/s^2 (at rest it points *up*, ``-g``). The returned vectors are the unit direction of gravity (**down**)
in the camera frame. A level camera (image x axis horizontal, optical axis horizontal) sees ``(0, 1, 0)``.
"""

from __future__ import annotations

import numpy as np

from fwstab.errors import InputError
from fwstab.imu.data import ImuData


def _rot_t_ez(q: np.ndarray) -> np.ndarray:
    """``R(q)^T e_z`` for unit quaternions ``(N, 4)`` (the earth's z axis in the sensor frame)."""
    w, x, y, z = q.T
    return np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)


def gravity_in_camera(imu: ImuData, times: np.ndarray, tau_acc: float = 3.0) -> np.ndarray:
    """``(N, 3)`` unit gravity (down) directions in the camera frame at ``times`` (IMU clock, s), from VQF
    over the whole log (resampled to its median rate when the samples are not evenly spaced) and
    interpolated linearly (renormalised). Without accelerometer samples: one error line."""
    from vqf import VQF

    if imu.accel is None:
        raise InputError(None, "horizon_lock needs accelerometer samples (ax, ay, az) in the IMU log; it has none")
    t = np.asarray(imu.t, dtype=np.float64)
    if len(t) < 2:
        raise InputError(None, "horizon_lock needs at least 2 IMU samples")
    dt = float(np.median(np.diff(t)))
    tu = np.arange(t[0], t[-1] + 0.5 * dt, dt)
    gyr = np.ascontiguousarray(np.stack([np.interp(tu, t, imu.gyro[:, k]) for k in range(3)], -1))
    acc = np.ascontiguousarray(np.stack([np.interp(tu, t, imu.accel[:, k]) for k in range(3)], -1))
    f = VQF(dt, tauAcc=float(tau_acc))
    q = np.asarray(f.updateBatch(gyr, acc)["quat6D"], dtype=np.float64)
    down = -_rot_t_ez(q)
    times = np.asarray(times, dtype=np.float64)
    g = np.stack([np.interp(times, tu, down[:, k]) for k in range(3)], -1)
    return g / np.linalg.norm(g, axis=-1, keepdims=True)


def roll_pitch_to_gravity(g_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(roll, pitch)`` (rad, ``(N,)`` each) of a camera that sees gravity ``g_cam (N, 3)``: roll about the
    optical axis ``atan2(g_x, g_y)`` (positive = the camera turned its x axis towards its y axis, as
    :func:`fwstab.geometry.quaternion.quat_from_euler`), then the optical axis' elevation below the horizon
    ``atan2(g_z, hypot(g_x, g_y))`` (positive = looking down)."""
    g = np.asarray(g_cam, dtype=np.float64)
    roll = np.arctan2(g[:, 0], g[:, 1])
    pitch = np.arctan2(g[:, 2], np.hypot(g[:, 0], g[:, 1]))
    return roll, pitch

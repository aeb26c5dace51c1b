"""The geometry written once for numpy arrays and torch tensors (:mod:`fwstab.geometry.xp`): the camera models,
the quaternion functions and the gyro integration give the same numbers on either (float64, to 1e-12; numpy's
``sin`` / ``atan2`` may round the last bit differently from torch's), and each returns the kind it was given."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from kornia.geometry import conversions

from fwstab.geometry import quaternion as Q
from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO, FisheyeCamera, PinholeCamera
from fwstab.geometry.rotations import qexp, qmul
from fwstab.imu.integrate import OrientationTrack, cumulative_quat_product, integrate_gyro

CAMERAS = {
    "fisheye": WALKSNAIL_AVATAR_PRO,
    "fisheye_folding": FisheyeCamera(640, 360, 300.0, 300.0, 319.5, 179.5, dist=(0.1, -0.3, 0.05, -0.01)),
    "pinhole": PinholeCamera(800, 600, 573.85, 575.04, 406.01, 309.01, (0.1, -0.05, 0.002, 0.001, 0.01)),
}
RNG = np.random.default_rng(7)
PIXELS = RNG.uniform([-50.0, -50.0], [1970.0, 1130.0], size=(4000, 2))
QUATS = Q.quat_normalize(RNG.normal(size=(500, 4)))


def same(a_np, a_t, tol: float = 1e-12) -> None:
    """``a_np`` is numpy, ``a_t`` a tensor, and they agree to ``tol`` (relative to 1 or their size)."""
    assert isinstance(a_np, np.ndarray) and isinstance(a_t, torch.Tensor)
    b = a_t.numpy()
    assert a_np.shape == b.shape and a_np.dtype == b.dtype
    np.testing.assert_allclose(a_np, b, rtol=tol, atol=tol)


@pytest.mark.parametrize("name", list(CAMERAS))
def test_camera_models_agree(name):
    cam = CAMERAS[name]
    rays = cam.unproject(PIXELS)
    same(rays, cam.unproject(torch.as_tensor(PIXELS)))
    same(cam.project(rays), cam.project(torch.as_tensor(rays)), tol=1e-9)  # px of up to ~2000: rel 5e-13
    assert np.abs(cam.project(rays) - PIXELS)[np.linalg.norm(rays[:, :2], axis=1) < 0.8].max() < 1e-6


@pytest.mark.parametrize("dist", [(-0.044, 0.022, -0.026, 0.008), (0.1, -0.3, 0.05, -0.01), (-0.2, 0.01, 0.0, 0.0)])
def test_fisheye_theta_max_is_torchs_sampling(dist):
    """The limit :attr:`theta_max` (numpy) is where the torch sampling it replaced put it."""
    k1, k2, k3, k4 = dist
    th = torch.linspace(0.0, math.pi, 20001, dtype=torch.float64)
    t2 = th * th
    bad = torch.nonzero(1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4))) <= 0)
    expect = math.pi if bad.numel() == 0 else float(th[bad[0, 0] - 1])
    assert FisheyeCamera(640, 360, 300.0, 300.0, 319.5, 179.5, dist=dist).theta_max == pytest.approx(expect, abs=1e-12)


def test_quaternion_functions_agree():
    q, r = QUATS, RNG.normal(size=(500, 3)) * np.array([[1.0], [1e-7], [3.0], [0.0]]).repeat(125, 0)
    qt, rt = torch.as_tensor(q), torch.as_tensor(r)
    t = RNG.uniform(0, 1, 500)
    for fn, args in [
        (Q.quat_exp, (r,)),
        (Q.quat_log, (q,)),
        (Q.quat_angle, (q,)),
        (Q.quat_canonical, (q,)),
        (Q.quat_conj, (q,)),
        (Q.quat_normalize, (q * 3.0,)),
        (Q.quat_mul, (q, q[::-1])),
        (Q.quat_angle_between, (q, q[::-1])),
        (Q.quat_distance, (q, -q[::-1])),
        (Q.quat_rotate, (q, r)),
        (Q.quat_slerp, (q, q[::-1], t)),
        (Q.quat_to_matrix, (q,)),
        (Q.quat_to_euler, (q,)),
        (Q.quat_from_axis_angle, (r[:3] + 1.0, 0.3)),
        (Q.quat_from_euler, (r[:, 0], r[:, 1], r[:, 2])),
    ]:
        targs = [torch.as_tensor(a.copy()) if isinstance(a, np.ndarray) else a for a in args]
        same(fn(*args), fn(*targs))
    same(Q.quat_mean(q[:5] * np.sign(q[:5, :1])), Q.quat_mean(qt[:5] * qt[:5, :1].sign()))
    same(Q.quat_exp(r), torch.as_tensor(qexp(r)), tol=1e-14)  # and the numpy-only module's
    same(Q.quat_mul(q, q[::-1]), torch.as_tensor(qmul(q, q[::-1])), tol=0)
    assert isinstance(Q.quat_log(qt), torch.Tensor) and isinstance(rt, torch.Tensor)


def test_matrix_conversions_are_kornias():
    """On arrays, kornia's formulas in numpy: the same bits for the matrix, to 1e-15 for the quaternion (every
    branch of the trace test: near identity, near a half turn about each axis)."""
    near_pi = Q.quat_normalize(np.array([[1e-3, 1.0, 0.01, 0.0], [1e-3, 0.0, 1.0, 0.02], [1e-3, 0.01, 0.0, 1.0]]))
    q = np.concatenate([QUATS, near_pi, [[1.0, 0.0, 0.0, 0.0]]])
    m = conversions.quaternion_to_rotation_matrix(torch.as_tensor(q)).numpy()
    np.testing.assert_array_equal(Q.quat_to_matrix(q), m)
    same(Q.matrix_to_quat(m), Q.matrix_to_quat(torch.as_tensor(m)), tol=1e-15)
    assert Q.quat_distance(Q.matrix_to_quat(m), q).max() < 1e-12


def test_integration_is_numpy_and_matches_the_tensor_scan():
    t = np.cumsum(RNG.uniform(0.001, 0.003, 3000))
    gyro = RNG.normal(size=(3000, 3)) * 4.0
    q = integrate_gyro(t, gyro)
    assert isinstance(q, np.ndarray) and q.shape == (3000, 4)
    steps = Q.quat_exp(0.5 * (gyro[1:] + gyro[:-1]) * np.diff(t)[:, None])
    dq = np.concatenate([[[1.0, 0.0, 0.0, 0.0]], steps])
    same(q, cumulative_quat_product(torch.as_tensor(dq)))
    track = OrientationTrack(t, q)
    at = track.at(RNG.uniform(t[0], t[-1], 200))
    k = np.searchsorted(t, 0.5 * (t[10] + t[11]))
    assert Q.quat_angle_between(track.at(0.5 * (t[10] + t[11])), Q.quat_slerp(q[k - 1], q[k], 0.5)) < 1e-12
    assert isinstance(at, np.ndarray) and np.allclose(np.linalg.norm(at, axis=-1), 1.0, atol=1e-12)

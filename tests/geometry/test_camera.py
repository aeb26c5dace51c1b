"""Camera models (pinhole with OpenCV radial-tangential distortion, OpenCV fisheye) and rotation homographies.

Pixel ``(u, v)``: centre of the top-left pixel at ``(0, 0)``; camera x right, y down, z forward (OpenCV).
The numbers are checked against OpenCV's own ``cv2.projectPoints`` / ``cv2.undistortPoints`` and
``cv2.fisheye.projectPoints`` / ``cv2.fisheye.undistortPoints`` (OpenCV 5.1).
"""

from __future__ import annotations

import math
import re

import cv2
import numpy as np
import pytest
import torch

from fwstab.geometry.camera import (
    WALKSNAIL_AVATAR_PRO,
    FisheyeCamera,
    PinholeCamera,
    camera_from_dict,
    implausibility,
    readout_problem,
)
from fwstab.geometry.homography import rotation_homography
from fwstab.geometry.quaternion import quat_exp, quat_normalize, quat_to_matrix

F64 = torch.float64

FISHEYE = WALKSNAIL_AVATAR_PRO  # 1920x1080, fx=fy=940, D=(-0.044, 0.022, -0.026, 0.008)
FISHEYE_SMALL = WALKSNAIL_AVATAR_PRO.scaled(320, 180)
PINHOLE_BARREL = PinholeCamera(640, 480, 500.0, 505.0, 320.5, 239.5, (-0.28, 0.07, 0.001, -0.0005, 0.0))
PINHOLE_FULL = PinholeCamera(800, 600, 573.85, 575.04, 406.01, 309.01, (0.1, -0.05, 0.002, 0.001, 0.01))
PINHOLE_IDEAL = PinholeCamera(160, 90, 120.0, 118.0, 79.5, 44.5)

CAMERAS = {
    "fisheye": FISHEYE,
    "fisheye_small": FISHEYE_SMALL,
    "pinhole_barrel": PINHOLE_BARREL,
    "pinhole_full": PINHOLE_FULL,
    "pinhole_ideal": PINHOLE_IDEAL,
}


def chunked(fn, x: torch.Tensor, n: int = 8000) -> torch.Tensor:
    """``fn`` over the rows of ``x`` (``(N, C)``) in chunks: below torch's 32768-element grain size each op
    runs on one thread, which keeps these tests fast on a small, loaded machine."""
    return torch.cat([fn(c) for c in x.split(n)])


def cv_dist(cam) -> np.ndarray:
    return np.asarray(cam.dist, dtype=np.float64)


def random_rays(n: int, max_angle: float, seed: int = 0) -> torch.Tensor:
    """Unit rays at angles up to ``max_angle`` from the optical axis, uniform azimuth."""
    rng = np.random.default_rng(seed)
    th = rng.uniform(0, max_angle, n)
    th[:3] = [0.0, 1e-9, max_angle]
    ph = rng.uniform(-math.pi, math.pi, n)
    xyz = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1)
    return torch.tensor(xyz, dtype=F64)


# ------------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("name", list(CAMERAS))
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_project_unproject_whole_image(name, dtype):
    cam = CAMERAS[name]
    step = 1 if cam.width * cam.height <= 320 * 240 else 5
    grid = cam.pixel_grid(step=step, dtype=dtype)
    p = grid.reshape(-1, 2)
    assert p[-1].tolist() == [cam.width - 1, cam.height - 1]
    rays = chunked(cam.unproject, p)
    assert rays.dtype == dtype and rays.shape == (p.shape[0], 3)
    assert (rays.norm(dim=-1) - 1).abs().max() < (1e-6 if dtype == torch.float32 else 1e-14)
    assert (rays[..., 2] > 0).all()
    err = (chunked(cam.project, rays) - p).abs().max().item()
    assert err < (1e-3 if dtype == torch.float32 else 1e-8), err


@pytest.mark.parametrize("name", list(CAMERAS))
def test_unproject_project_rays(name):
    cam = CAMERAS[name]
    # the largest ray angle that still lands inside the image (the corners)
    w1, h1 = cam.width - 1, cam.height - 1
    corners = torch.tensor([[0.0, 0.0], [w1, 0], [0, h1], [w1, h1]], dtype=F64)
    max_angle = float(torch.acos(cam.unproject(corners)[:, 2]).min())
    rays = random_rays(2000, max_angle, seed=1)
    for dtype, tol in ((F64, 1e-10), (torch.float32, 1e-5)):
        r = rays.to(dtype)
        back = cam.unproject(cam.project(r))
        assert (back - r).abs().max() < tol, dtype
    # points, not only unit rays: project is scale invariant
    assert (cam.project(rays * 7.5) - cam.project(rays)).abs().max() < 1e-9


def test_fisheye_beyond_90_degrees():
    # 160 deg lens: rays past 90 deg from the axis project (theta = atan2(r, z)) and come back.
    cam = FISHEYE
    assert cam.theta_max == math.pi  # the polynomial of this profile increases all the way
    rays = random_rays(500, math.radians(100), seed=2)
    rays = rays[rays[:, 2] < 0.3]  # keep the wide ones
    assert (rays[:, 2] < 0).any()
    back = cam.unproject(cam.project(rays))
    assert (back - rays).abs().max() < 1e-10


def test_fisheye_theta_max_where_polynomial_turns():
    # theta_d = theta - 0.3 theta^3 stops increasing at theta = 1 / sqrt(0.9)
    cam = FisheyeCamera(100, 100, 50.0, 50.0, 49.5, 49.5, (-0.3, 0.0, 0.0, 0.0))
    assert abs(cam.theta_max - 1 / math.sqrt(0.9)) < 2e-4


# ----------------------------------------------------------------------------- closed forms
def test_principal_point_and_ideal_pinhole_numbers():
    for cam in CAMERAS.values():
        c = cam.project(torch.tensor([0.0, 0.0, 1.0], dtype=F64))
        assert torch.allclose(c, torch.tensor([cam.cx, cam.cy], dtype=F64), atol=1e-12)
        r = cam.unproject(torch.tensor([cam.cx, cam.cy], dtype=F64))
        assert torch.allclose(r, torch.tensor([0.0, 0.0, 1.0], dtype=F64), atol=1e-12)
    cam = PINHOLE_IDEAL
    p = cam.project(torch.tensor([[1.0, -2.0, 4.0], [0.3, 0.1, 1.0]], dtype=F64))
    expect = torch.tensor([[120 * 0.25 + 79.5, 118 * -0.5 + 44.5], [120 * 0.3 + 79.5, 118 * 0.1 + 44.5]], dtype=F64)
    assert torch.allclose(p, expect, atol=1e-12)
    # x right, y down: a point right of and below the axis lands right of and below the centre
    assert p[1, 0] > cam.cx and p[1, 1] > cam.cy


def test_fisheye_closed_form():
    cam = FISHEYE
    k1, k2, k3, k4 = cam.dist
    theta = math.radians(45)
    td = theta * (1 + k1 * theta**2 + k2 * theta**4 + k3 * theta**6 + k4 * theta**8)
    # a ray at 45 deg in the x-z plane, and one at 45 deg in the y-z plane
    p = cam.project(torch.tensor([[1.0, 0.0, 1.0], [0.0, 2.0, 2.0]], dtype=F64))
    assert torch.allclose(
        p, torch.tensor([[cam.cx + cam.fx * td, cam.cy], [cam.cx, cam.cy + cam.fy * td]], dtype=F64), atol=1e-10
    )


# ------------------------------------------------------------------------------------ OpenCV
@pytest.mark.parametrize("name", ["fisheye", "fisheye_small"])
def test_fisheye_matches_cv2_fisheye(name):
    cam = CAMERAS[name]
    assert hasattr(cv2.fisheye, "projectPoints") and hasattr(cv2.fisheye, "undistortPoints")
    rays = random_rays(3000, math.radians(80), seed=3)
    pts = (rays * torch.linspace(0.5, 20, rays.shape[0], dtype=F64)[:, None]).numpy()
    ref, _ = cv2.fisheye.projectPoints(pts[:, None, :], np.zeros(3), np.zeros(3), cam.K, cv_dist(cam))
    ours = cam.project(torch.tensor(pts)).numpy()
    assert np.abs(ours - ref[:, 0]).max() < 1e-8
    # undistortPoints returns normalized (x/z, y/z); compare over the whole image (all within 80 deg)
    pix = cam.pixel_grid(step=cam.width // 80, dtype=F64).reshape(-1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-14)
    und = cv2.fisheye.undistortPoints(pix.numpy()[:, None, :], cam.K, cv_dist(cam), criteria=crit)[:, 0]
    rays_ours = chunked(cam.unproject, pix).numpy()
    assert np.abs(rays_ours[:, :2] / rays_ours[:, 2:] - und).max() < 1e-8


@pytest.mark.parametrize("name", ["pinhole_barrel", "pinhole_full", "pinhole_ideal"])
def test_pinhole_matches_cv2(name):
    cam = CAMERAS[name]
    assert hasattr(cv2, "projectPoints") and hasattr(cv2, "undistortPoints")
    pix = cam.pixel_grid(step=9, dtype=F64).reshape(-1, 2)
    rays = cam.unproject(pix)
    pts = (rays * torch.linspace(0.5, 20, rays.shape[0], dtype=F64)[:, None]).numpy()
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), cam.K, cv_dist(cam))
    assert np.abs(cam.project(torch.tensor(pts)).numpy() - ref[:, 0]).max() < 1e-8
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-14)
    und = cv2.undistortPoints(pix.numpy()[:, None, :], cam.K, cv_dist(cam), criteria=crit)[:, 0]
    r = rays.numpy()
    assert np.abs(r[:, :2] / r[:, 2:] - und).max() < 1e-7


def test_pinhole_four_coefficients_pad_k3():
    cam = PinholeCamera(64, 48, 50.0, 50.0, 31.5, 23.5, (-0.1, 0.01, 0.001, 0.002))
    assert cam.dist == (-0.1, 0.01, 0.001, 0.002, 0.0)
    pts = np.array([[0.2, -0.1, 1.0], [-0.3, 0.25, 1.0]])
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), cam.K, np.array([-0.1, 0.01, 0.001, 0.002]))
    assert np.abs(cam.project(torch.tensor(pts)).numpy() - ref[:, 0]).max() < 1e-10


# ----------------------------------------------------------------------- scaling, grid, dicts
def test_scaled_is_pixel_centre_aware():
    cam = FISHEYE
    half = cam.scaled(960, 540)
    assert (half.width, half.height, half.fx, half.fy) == (960, 540, 470.0, 470.0)
    assert half.cx == (913.0 + 0.5) / 2 - 0.5 and half.cy == (562.0 + 0.5) / 2 - 0.5
    assert half.dist == cam.dist
    rays = random_rays(200, 1.0, seed=4)
    p_full = cam.project(rays)
    p_half = half.project(rays)
    # the same ray hits the same point of the image: (p + 0.5) scales with the image
    assert torch.allclose(p_half, (p_full + 0.5) * 0.5 - 0.5, atol=1e-10)
    back = half.scaled(1920, 1080)
    assert back == cam


def test_zoomed_and_K():
    cam = PINHOLE_FULL.zoomed(1.25)
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (573.85 * 1.25, 575.04 * 1.25, 406.01, 309.01)
    assert np.array_equal(PINHOLE_IDEAL.K, np.array([[120.0, 0, 79.5], [0, 118.0, 44.5], [0, 0, 1]]))
    assert PINHOLE_IDEAL.K_tensor().dtype == F64
    K32 = PINHOLE_IDEAL.K_tensor(torch.float32)
    assert torch.equal(K32, torch.tensor(PINHOLE_IDEAL.K, dtype=torch.float32))


def test_pixel_grid_includes_last_row_and_column():
    cam = PinholeCamera(10, 7, 5.0, 5.0, 4.5, 3.0)
    g = cam.pixel_grid(step=4)
    assert g.shape == (3, 4, 2) and g.dtype == torch.float32
    assert g[0, :, 0].tolist() == [0.0, 4.0, 8.0, 9.0]
    assert g[:, 0, 1].tolist() == [0.0, 4.0, 6.0]
    full = cam.pixel_grid()
    assert full.shape == (7, 10, 2) and full[6, 9].tolist() == [9.0, 6.0]


@pytest.mark.parametrize("name", list(CAMERAS))
def test_dict_round_trip(name):
    cam = CAMERAS[name]
    d = cam.to_dict()
    assert d["model"] == cam.kind
    assert camera_from_dict(d) == cam


def test_camera_from_dict_forms_and_errors():
    K = [[940.0, 0, 913.0], [0, 940.0, 562.0], [0, 0, 1]]
    cam = camera_from_dict(
        {"model": "opencv_fisheye", "width": 1920, "height": 1080, "K": K, "dist": [-0.044, 0.022, -0.026, 0.008]}
    )
    assert cam == FISHEYE
    assert isinstance(camera_from_dict({**FISHEYE.to_dict(), "model": "KANNALA_BRANDT"}), FisheyeCamera)
    pin = camera_from_dict({"width": 160, "height": 90, "fx": 120, "fy": 118, "cx": 79.5, "cy": 44.5})
    assert pin == PINHOLE_IDEAL  # model defaults to pinhole, dist to zeros
    with pytest.raises(ValueError, match="unknown camera model 'equirect'"):
        camera_from_dict({"model": "equirect"})
    with pytest.raises(ValueError, match="focal"):
        camera_from_dict({**PINHOLE_IDEAL.to_dict(), "focal": 3})
    with pytest.raises(ValueError, match=r"missing.*'fy'"):
        camera_from_dict({"width": 160, "height": 90, "fx": 120, "cx": 79.5, "cy": 44.5})
    with pytest.raises(ValueError, match="4 coefficients"):
        camera_from_dict({**FISHEYE.to_dict(), "dist": [0.1, 0.2]})
    with pytest.raises(ValueError, match="up to 5"):
        PinholeCamera(10, 10, 1.0, 1.0, 5.0, 5.0, (0.1,) * 6)


# --------------------------------------------------------------------------------- plausibility
@pytest.mark.parametrize(
    "change, problem",
    [
        ({"fx": 1e12}, r"fx=1e\+12 is 5\.21e\+08 x the image width 1920"),
        ({"fx": 1e-9, "fy": 1e-9}, r"fx=1e-09 is 5\.21e-13 x the image width"),
        ({"fy": 90.0}, r"fx / fy = 940 / 90 = 10\.4 \(a lens has 0\.1\.\.10\)"),
        ({"cx": 1e6}, r"principal point cx=1e\+06 lies outside the 1920x1080 frame"),
        ({"cy": -200.0}, r"principal point cy=-200 lies outside"),
        ({"dist": (1e6, 0, 0, 0)}, r"distortion coefficient k1=1e\+06: its term is"),
        ({"dist": (-1e6, 0, 0, 0)}, r"fold the image: theta_d stops increasing at radius 0\.000367, short of"),
        ({"dist": (-1e6,) * 4}, r"fold the image"),
        ({"dist": (1e6,) * 4}, r"distortion coefficient k1=1e\+06: its term is 114 x"),
        ({"dist": (0, 0, 0, 1e12)}, r"distortion coefficient k4=1e\+12: its term is 24\.9 x"),
    ],
)
def test_implausible_fisheye(change, problem):
    from dataclasses import replace

    got = implausibility(replace(WALKSNAIL_AVATAR_PRO, **change))
    assert got is not None and re.search(problem, got), got


def test_plausible_lenses_pass():
    assert implausibility(WALKSNAIL_AVATAR_PRO) is None and implausibility(PINHOLE_IDEAL) is None
    # a long lens leaves its high orders unconstrained: k4 = 1e4 is harmless over a 13 deg field; on a wide lens
    # a lone k4 = 1e6 makes its term 4.5x at the corner (the database's profiles reach 4.8x): within the bounds
    assert implausibility(FisheyeCamera(1920, 1080, 940.0, 940.0, 959.5, 539.5, (0.0, 0.0, 0.0, 1e6))) is None
    tele = FisheyeCamera(3840, 2160, 3.0 * 3840, 3.0 * 3840, 1919.5, 1079.5, (0.2, -3.0, 50.0, 1e4))
    assert implausibility(tele) is None
    # the margin: a principal point 5 % outside the frame (an asymmetric crop) passes, 15 % does not
    assert implausibility(PinholeCamera(1000, 500, 800, 800, -50.0, 250.0)) is None
    assert "outside" in implausibility(PinholeCamera(1000, 500, 800, 800, -150.0, 250.0))
    assert "k1=-50" in implausibility(PinholeCamera(1000, 500, 800, 800, 499.5, 249.5, (-50.0, 0, 0, 0, 0)))


def test_camera_from_dict_refuses_implausible_intrinsics():
    with pytest.raises(ValueError, match="principal point cx=900 lies outside the 160x90 frame"):
        camera_from_dict({**PINHOLE_IDEAL.to_dict(), "cx": 900.0})
    with pytest.raises(ValueError, match="K must be a 3x3 matrix"):
        camera_from_dict({"width": 160, "height": 90, "K": [1, 2]})


def test_readout_problem():
    assert readout_problem(0.0) is None and readout_problem(0.033, 29.97) is None
    assert readout_problem(0.0345, 29.97) is None  # within 5 % of the frame period
    assert readout_problem(-0.001, 30.0) == "is negative (0 = global shutter)"
    assert readout_problem(1e6, 29.97) == "is longer than a frame (33.37 ms at 29.97 fps)"
    assert readout_problem(2.0) == "is longer than any camera's (1 s)"
    assert readout_problem(float("nan")) == "is not a finite number"


# --------------------------------------------------------------------- broadcasting, gradients
@pytest.mark.parametrize("name", ["fisheye_small", "pinhole_barrel"])
def test_broadcasting(name):
    cam = CAMERAS[name]
    rays = random_rays(2 * 3 * 5, 0.6, seed=5).reshape(2, 3, 5, 3)
    p = cam.project(rays)
    assert p.shape == (2, 3, 5, 2)
    assert torch.equal(p[1, 2], cam.project(rays[1, 2]))
    assert cam.unproject(p).shape == (2, 3, 5, 3)
    assert cam.project(rays[0, 0, 0]).shape == (2,)


@pytest.mark.parametrize("name", ["fisheye_small", "pinhole_barrel", "pinhole_ideal"])
def test_gradcheck_project_unproject(name):
    cam = CAMERAS[name]
    rays = random_rays(6, 0.6, seed=6)[3:]  # skip the exact-axis rays
    pts = (rays * 2.0).requires_grad_()
    assert torch.autograd.gradcheck(cam.project, (pts,), eps=1e-6, atol=1e-5, rtol=1e-4)
    pix = cam.project(rays).detach().requires_grad_()
    assert torch.autograd.gradcheck(cam.unproject, (pix,), eps=1e-6, atol=1e-6, rtol=1e-4)


def test_fisheye_gradient_finite_on_axis():
    pts = torch.tensor([[0.0, 0.0, 1.0]], dtype=F64, requires_grad=True)
    (g,) = torch.autograd.grad(FISHEYE.project(pts).sum(), pts)
    assert torch.isfinite(g).all()
    # d(u)/dx at the axis is fx / z (the lens is a pinhole there)
    jac = torch.autograd.functional.jacobian(FISHEYE.project, pts.detach()[0])
    assert torch.allclose(jac[:, :2], torch.diag(torch.tensor([940.0, 940.0], dtype=F64)), atol=1e-9)


# ---------------------------------------------------------------------------------- homography
def test_rotation_homography_maps_views():
    cam = PINHOLE_IDEAL
    K = cam.K_tensor()
    g = torch.Generator().manual_seed(7)
    q_a = quat_exp(torch.randn(3, generator=g, dtype=F64) * 0.1)
    q_b = quat_exp(torch.randn(3, generator=g, dtype=F64) * 0.1)
    R_a, R_b = quat_to_matrix(q_a), quat_to_matrix(q_b)
    # world points in front of both views
    X = torch.randn(200, 3, generator=g, dtype=F64) * torch.tensor([0.3, 0.3, 0.0], dtype=F64) + torch.tensor(
        [0.0, 0.0, 5.0], dtype=F64
    )
    x_a = cam.project(X @ R_a)  # camera coords = R^T X_world (rows: X R)
    x_b = cam.project(X @ R_b)
    H = rotation_homography(K, q_a, q_b)
    assert H.shape == (3, 3)
    h = torch.cat([x_a, torch.ones(200, 1, dtype=F64)], -1) @ H.T
    assert (h[:, :2] / h[:, 2:] - x_b).abs().max() < 1e-9
    # identity for equal orientations; inverse for the swapped pair
    assert torch.allclose(rotation_homography(K, q_a, q_a), torch.eye(3, dtype=F64), atol=1e-12)
    H_ba = rotation_homography(K, q_b, q_a)
    assert torch.allclose(H_ba @ H, torch.eye(3, dtype=F64), atol=1e-12)


def test_rotation_homography_other_K_and_batch():
    cam_a, cam_b = PINHOLE_IDEAL, PINHOLE_IDEAL.zoomed(1.3)
    q = quat_normalize(torch.randn(4, 2, 4, dtype=F64, generator=torch.Generator().manual_seed(8)))
    q = quat_normalize(q * torch.tensor([1.0, 0.05, 0.05, 0.05], dtype=F64) + torch.tensor([1.0, 0, 0, 0], dtype=F64))
    H = rotation_homography(cam_a.K_tensor(), q[:, 0], q[:, 1], cam_b.K_tensor())
    assert H.shape == (4, 3, 3)
    X = torch.tensor([[0.2, -0.1, 3.0], [0.0, 0.0, 1.0], [-0.3, 0.2, 2.0]], dtype=F64)
    for i in range(4):
        xa = cam_a.project(X @ quat_to_matrix(q[i, 0]))
        xb = cam_b.project(X @ quat_to_matrix(q[i, 1]))
        h = torch.cat([xa, torch.ones(3, 1, dtype=F64)], -1) @ H[i].T
        assert (h[:, :2] / h[:, 2:] - xb).abs().max() < 1e-9

"""The warp geometry (one output->source implementation), coarse grids, the OpenCV backend's dense maps and
4:2:0 chroma maps, and the torch (grid_sample) warp vs OpenCV."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import torch

from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO, PinholeCamera
from fwstab.geometry.quaternion import quat_from_euler, quat_to_matrix
from fwstab.warp.backends.opencv import OpenCVBackend, RemapMaps, maps_from_grid, warp_bgr, warp_yuv420
from fwstab.warp.core import interp_rows, output_K, output_rays, output_to_source, warp_torch
from fwstab.warp.grid import (
    CoarseGrid,
    GridOptions,
    auto_sparse,
    auto_step,
    coarse_axis,
    coarse_points,
    coarse_source_map,
    iter_grids,
    lagrange_matrix,
)

torch.set_num_threads(1)

CAM = WALKSNAIL_AVATAR_PRO  # 1920x1080 OpenCV fisheye
PIN = PinholeCamera(width=640, height=360, fx=330.0, fy=330.0, cx=319.5, cy=179.5, dist=(-0.05, 0.01, 0, 0, 0))


def _rotation(n_rows: int = 17, scale: float = 1.0, seed: int = 0):
    """A virtual orientation and real per-row orientations of a rolling-shutter frame in fast motion
    (the rows sweep ~4.6 deg of roll / 2.9 deg pitch / 1.7 deg yaw over the readout)."""
    g = torch.Generator().manual_seed(seed)
    base = (torch.rand(3, generator=g, dtype=torch.float64) - 0.5) * 0.1
    s = torch.linspace(-0.5, 0.5, n_rows, dtype=torch.float64)
    qr = quat_from_euler(base[0] + 0.08 * s * scale, base[1] + 0.05 * s * scale, base[2] + 0.03 * s * scale)
    qv = quat_from_euler(
        torch.tensor(0.01, dtype=torch.float64),
        torch.tensor(-0.02, dtype=torch.float64),
        torch.tensor(0.015, dtype=torch.float64),
    )
    return qv, qr


def _exact(p: np.ndarray, K, qv, qr, camera) -> np.ndarray:
    """The converged per-pixel map (12 steps, secant) at pixels ``p (N, 2)``."""
    return output_to_source(p, K, qv, qr, camera, 12, secant=True, extrapolate_rows=True).numpy()


def remap_maps(camera, K, qv, qr, W, H, step=16, fixed_point=True, sparse=None) -> RemapMaps:
    """One frame's dense maps (the stabilize app's path: a grid, then the OpenCV backend)."""
    options = GridOptions(step=step, sparse=sparse)
    grid = next(iter_grids(camera, K, qv[None], qr[None], width=W, height=H, options=options))
    return maps_from_grid(grid, fixed_point=fixed_point)


def _reference(p, K, qv, qr, camera, iterations=3):
    """The output->source map written with 3x3 matrix products (the textbook form, rows held beyond the
    sensor): what the element-wise :func:`output_to_source` must reproduce."""
    d = (quat_to_matrix(qv).unsqueeze(-3) @ output_rays(p, K).unsqueeze(-1)).squeeze(-1)
    y = torch.full_like(p[..., 1], (camera.height - 1) / 2.0)
    for _ in range(iterations):
        Rr = quat_to_matrix(interp_rows(qr, y, camera.height))
        src = camera.project((Rr.transpose(-1, -2) @ d.unsqueeze(-1)).squeeze(-1))
        y = src[..., 1]
    return src


def _inside(src: np.ndarray, w: int, h: int) -> np.ndarray:
    return (src[..., 0] >= 0) & (src[..., 0] <= w - 1) & (src[..., 1] >= 0) & (src[..., 1] <= h - 1)


@pytest.mark.parametrize("camera", [CAM, PIN], ids=["fisheye", "pinhole"])
def test_output_to_source_matches_the_matrix_form(camera):
    """One implementation serves the losses (rows held beyond the sensor, differentiable) and the grids and
    zoom (rows extrapolated): it agrees with the 3x3-matrix form to 1e-9 px, values and gradients, for any
    quaternion sign and broadcast layout, and the extrapolated variant agrees wherever the rows are on the
    sensor."""
    qv, qr = _rotation()
    qv = torch.stack([qv, qv]) * torch.tensor([[1.0], [-1.0]], dtype=torch.float64)  # sign must not matter
    qr = torch.stack([qr, -qr])
    K = output_K(camera, torch.tensor([1.0, 1.2], dtype=torch.float64))
    g = torch.Generator().manual_seed(1)
    p = torch.rand(500, 2, generator=g, dtype=torch.float64) * torch.tensor([camera.width, camera.height])
    qv_g, qr_g = qv.clone().requires_grad_(True), qr.clone().requires_grad_(True)
    fast = output_to_source(p, K, qv_g, qr_g, camera)
    ref = _reference(p.expand(2, -1, -1), K, qv, qr, camera)
    assert fast.shape == (2, 500, 2)
    assert (fast - ref).abs().max().item() < 1e-9
    gv, gr = torch.autograd.grad(fast.sin().sum(), (qv_g, qr_g))
    qv_r, qr_r = qv.clone().requires_grad_(True), qr.clone().requires_grad_(True)
    rv, rr = torch.autograd.grad(_reference(p.expand(2, -1, -1), K, qv_r, qr_r, camera).sin().sum(), (qv_r, qr_r))
    assert (gv - rv).abs().max().item() < 1e-9 * rv.abs().max().item()
    assert (gr - rr).abs().max().item() < 1e-9 * rr.abs().max().item()
    # broadcasting: per-frame calls and a shared K / expanded points give the same points
    one = output_to_source(p, K[1], qv[1], qr[1], camera)
    assert one.shape == (500, 2) and torch.equal(one, fast[1].detach())
    lead = output_to_source(p.expand(3, 2, -1, -1), K, qv, qr, camera)
    assert lead.shape == (3, 2, 500, 2) and torch.equal(lead[2], fast.detach())
    # rows extrapolated beyond the sensor (the grids' choice): the same points where the rows are on it
    ext = output_to_source(p, K, qv, qr, camera, extrapolate_rows=True)
    inside = torch.as_tensor(_inside(ref.numpy(), camera.width, camera.height))
    assert inside.float().mean() > 0.8
    assert (ext - ref).abs().max(-1).values[inside].max().item() < 1e-3
    # float32 on request; the grids' nodes are exactly output_to_source at the nodes
    assert output_to_source(p, K, qv, qr, camera, dtype=torch.float32).dtype == torch.float32
    pts = coarse_points(camera.width, camera.height, 16)
    nodes = coarse_source_map(
        camera, K[0], qv[0], qr[0], width=camera.width, height=camera.height, two_level=False, dtype=torch.float64
    )
    direct = output_to_source(pts.reshape(-1, 2), K[0], qv[0], qr[0], camera, extrapolate_rows=True)
    assert np.array_equal(nodes[0], direct.reshape(pts.shape).to(torch.float32).numpy())


def test_auto_step():
    assert [auto_step(w) for w in (1920, 1440, 960, 640, 160)] == [16, 12, 8, 4, 4]
    assert [auto_sparse(w, auto_step(w)) for w in (1920, 640, 160)] == [4, 5, 1]
    assert auto_sparse(640, 16) == 1  # a coarse grid already ~width/30 apart: every point


def test_coarse_grid_covers_the_image():
    ax = coarse_axis(1920, 16)
    assert ax[0] == -0.5 and ax[1] - ax[0] == 16 and ax[-1] >= 1919
    with pytest.raises(ValueError, match="multiple of 4"):
        coarse_axis(100, 10)


def test_grid_options_and_iter_grids():
    cfg = {"map_step": "auto", "map_sparse": "auto", "batch": 3}
    from omegaconf import OmegaConf

    o = GridOptions.from_config(OmegaConf.create(cfg))
    assert o == GridOptions(step=None, sparse=None, batch=3) and o.resolve(1920) == (16, 4)
    o = GridOptions.from_config(OmegaConf.create({"map_step": 8, "map_sparse": 2, "batch": 1}))
    assert o == GridOptions(step=8, sparse=2, batch=1) and o.resolve(1920) == (8, 2)
    cam = PIN
    qv, qr = _rotation()
    K = output_K(cam, torch.tensor([1.0, 1.1, 1.2], dtype=torch.float64))
    grids = list(iter_grids(cam, K, qv.expand(3, 4), qr.expand(3, -1, -1), width=640, height=360, options=o))
    assert len(grids) == 3 and all(g.step == 8 and (g.width, g.height) == (640, 360) for g in grids)
    whole = coarse_source_map(cam, K, qv.expand(3, 4), qr.expand(3, -1, -1), width=640, height=360, step=8, sparse=2)
    assert all(np.array_equal(g.luma, w) for g, w in zip(grids, whole, strict=True))  # batches change nothing
    assert grids[0].luma.dtype == np.float32 and grids[0].luma.flags.c_contiguous
    np.testing.assert_array_equal(grids[1].chroma(), (grids[1].luma - np.float32(0.5)) * np.float32(0.5))


@pytest.mark.parametrize("fixed_point", [False, True])
def test_coarse_map_error_pure_rotation_rolling_shutter(fixed_point):
    """Step-16 map upsampled to 1080p vs the exact per-pixel map (every 5th pixel, edges included)."""
    qv, qr = _rotation()
    W, H = CAM.width, CAM.height
    K = output_K(CAM, 1.0)
    m = remap_maps(CAM, K, qv, qr, W, H, step=16, fixed_point=fixed_point)
    dense = m.dense()
    xs = np.r_[np.arange(0, W, 5), W - 1]
    ys = np.r_[np.arange(0, H, 5), H - 1]
    gx, gy = np.meshgrid(xs, ys)
    exact = _exact(np.stack([gx, gy], -1).reshape(-1, 2), K, qv, qr, CAM).reshape(len(ys), len(xs), 2)
    err = np.abs(dense[gy, gx] - exact).max(-1)
    ok = _inside(exact, W, H)
    assert ok.mean() > 0.9
    limit = 0.1
    assert err[ok].max() < limit, f"coarse-map error {err[ok].max():.4f} px"
    if fixed_point:  # 1/32 px quantization on top of the interpolation
        float_err = np.abs(remap_maps(CAM, K, qv, qr, W, H, 16, fixed_point=False).dense()[gy, gx] - exact)
        assert err[ok].max() <= float_err.max(-1)[ok].max() + 1 / 32 + 1e-4


@pytest.mark.parametrize("speed", [1.0, 3.0])
def test_two_level_row_search_converges(speed):
    """The coarse map's landing-row search (every other point, secant) converges where output_to_source's 3
    plain steps do not: rolling-shutter rows sweeping ~5 deg (speed 1, ~10 rad/s) to ~14 deg (~30 rad/s)."""
    qv, qr = _rotation(scale=speed)
    K = output_K(CAM, 1.0)
    pts = coarse_points(CAM.width, CAM.height, 16)
    exact = _exact(pts.reshape(-1, 2), K, qv, qr, CAM).reshape(pts.shape)
    ok = _inside(exact, CAM.width, CAM.height)
    two = coarse_source_map(CAM, K, qv, qr, width=CAM.width, height=CAM.height)[0]
    plain = coarse_source_map(CAM, K, qv, qr, width=CAM.width, height=CAM.height, two_level=False)[0]
    err_two = np.abs(two - exact).max(-1)[ok].max()
    err_plain = np.abs(plain - exact).max(-1)[ok].max()
    assert err_two < 0.05 and err_plain > 4 * err_two, (err_two, err_plain)


def test_lagrange_matrix_reproduces_cubics():
    """Cubic Lagrange interpolation is exact for cubic polynomials and at the nodes."""
    m = lagrange_matrix(23, 4)
    assert m.shape == (23, 23 // 4 + 4)
    nodes = (np.arange(m.shape[1]) - 1.0) * 4
    x = np.arange(23.0)
    f = lambda t: 0.3 * t**3 - 2 * t**2 + t - 5  # noqa: E731
    assert np.abs(m @ f(nodes) - f(x)).max() < 1e-9
    assert np.allclose(m[::4] @ np.eye(m.shape[1]), np.eye(m.shape[1])[1 : 1 + len(x[::4])])


@pytest.mark.parametrize("speed", [1.0, 3.0])
def test_sparse_coarse_map_matches_exact(speed):
    """Geometry on every 4th coarse point (64 px) + cubic interpolation: as accurate as the full grid."""
    qv, qr = _rotation(scale=speed)
    K = output_K(CAM, 1.0)
    pts = coarse_points(CAM.width, CAM.height, 16)
    exact = _exact(pts.reshape(-1, 2), K, qv, qr, CAM).reshape(pts.shape)
    ok = _inside(exact, CAM.width, CAM.height)
    sparse = coarse_source_map(CAM, K, qv, qr, width=CAM.width, height=CAM.height, sparse=4)[0]
    full = coarse_source_map(CAM, K, qv, qr, width=CAM.width, height=CAM.height)[0]
    err_sparse = np.abs(sparse - exact).max(-1)[ok].max()
    err_full = np.abs(full - exact).max(-1)[ok].max()
    assert err_sparse < 0.04 and err_sparse < err_full + 0.01, (err_sparse, err_full)
    coarser = coarse_source_map(CAM, K, qv, qr, width=CAM.width, height=CAM.height, sparse=16)[0]
    assert np.abs(coarser - exact).max(-1)[ok].max() > 2 * err_sparse  # the test can tell


def test_chroma_maps_consistent_with_luma():
    """Chroma (xc, yc) sits at luma (2xc + 0.5, 2yc + 0.5): map = (M_luma there - 0.5) / 2."""
    qv, qr = _rotation()
    W, H = 640, 360
    cam = CAM.scaled(W, H)
    K = output_K(cam, 1.1)
    m = remap_maps(cam, K, qv, qr, W, H, step=16, fixed_point=False)
    ch = m.dense("chroma")
    assert ch.shape == (H // 2, W // 2, 2)
    gx, gy = np.meshgrid(np.arange(W // 2), np.arange(H // 2))
    luma_pos = np.stack([2 * gx + 0.5, 2 * gy + 0.5], -1).reshape(-1, 2)
    exact = (_exact(luma_pos, K, qv, qr, cam).reshape(H // 2, W // 2, 2) - 0.5) / 2
    ok = _inside(exact, W // 2, H // 2)
    assert np.abs(ch - exact).max(-1)[ok].max() < 0.05  # chroma px
    # images: a chroma plane that is the luma plane downsampled stays its downsampled warp
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    Y = (128 + 60 * np.sin(xx / 23.0) * np.cos(yy / 17.0)).astype(np.uint8)
    U = cv2.resize(Y, (W // 2, H // 2), interpolation=cv2.INTER_AREA)
    m8 = remap_maps(cam, K, qv, qr, W, H, step=16, fixed_point=True)
    wy, wu, wv = warp_yuv420((Y, U, U.copy()), m8)
    expect = cv2.resize(wy, (W // 2, H // 2), interpolation=cv2.INTER_AREA).astype(int)
    inner = (slice(8, -8), slice(8, -8))
    valid = cv2.erode(ok.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)[inner]
    assert np.abs(wu.astype(int) - expect)[inner][valid].mean() < 1.0
    assert np.array_equal(wu, wv)


def test_warp_in_place_and_bgr():
    qv, qr = _rotation()
    cam = CAM.scaled(320, 180)
    m = remap_maps(cam, output_K(cam, 1.2), qv, qr, 320, 180, step=16, fixed_point=True)
    Y = np.full((180, 320), 100, np.uint8)
    U = np.full((90, 160), 90, np.uint8)
    out = (np.zeros((180, 320), np.uint8), np.zeros((90, 160), np.uint8), np.zeros((90, 160), np.uint8))
    res = warp_yuv420((Y, U, U), m, out=out)
    assert all(r is o for r, o in zip(res, out, strict=True))
    assert out[0][90, 160] == 100 and out[1][45, 80] == 90
    bgr = warp_bgr(np.full((180, 320, 3), 7, np.uint8), m)
    assert bgr.shape == (180, 320, 3) and bgr[90, 160, 1] == 7
    grids = iter_grids(
        cam,
        output_K(cam, 1.2),
        qv[None].expand(3, 4),
        qr[None].expand(3, -1, -1),
        width=320,
        height=180,
        options=GridOptions(step=16, batch=2),
    )
    backend = OpenCVBackend(fixed_point=True)
    maps = [backend.prepare(g) for g in grids]
    assert len(maps) == 3 and np.array_equal(maps[2].luma[0], m.luma[0])


def test_torch_identity_warp_is_exact():
    """Pinhole, zoom 1, no rotation: the torch warp returns the input (pixel-centre convention)."""
    cam = PinholeCamera(width=64, height=48, fx=50.0, fy=50.0, cx=31.5, cy=23.5)
    img = torch.rand(1, 3, 48, 64, dtype=torch.float32)
    q = torch.tensor([[1.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
    out = warp_torch(img, output_K(cam, 1.0), q, q[:, None], cam, 48, 64)
    assert torch.allclose(out, img, atol=1e-5)


def _texture(W: int, H: int) -> np.ndarray:
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    return (0.5 + 0.2 * np.sin(xx / 13.0 + 0.3) * np.cos(yy / 11.0) + 0.15 * np.sin((xx + yy) / 29.0)).astype(
        np.float32
    )


def test_torch_and_opencv_warps_agree():
    """Known pure rotation with rolling shutter: the grid_sample source coordinates and the fixed-point
    cv2 maps agree to 0.1 px, and so do the warped images of a smooth texture (960x540, the step that
    matches 16 px at 1080p)."""
    W, H = 960, 540
    cam = CAM.scaled(W, H)
    qv, qr = _rotation()
    K = output_K(cam, 1.15)
    m = remap_maps(cam, K, qv, qr, W, H, step=auto_step(W), fixed_point=True)
    exact = (
        output_to_source(
            torch.as_tensor(np.stack(np.meshgrid(np.arange(W), np.arange(H)), -1).reshape(-1, 2), dtype=torch.float64),
            K,
            qv,
            qr,
            cam,
            6,
        )
        .reshape(H, W, 2)
        .numpy()
    )  # what warp_torch samples (6 iterations)
    ok = _inside(exact, W, H)
    map_err = np.abs(m.dense() - exact).max(-1)[ok].max()
    assert map_err < 0.1
    tex = _texture(W, H)
    cv = cv2.remap(tex, m.luma[0], m.luma[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    tt = warp_torch(torch.as_tensor(tex)[None, None], K, qv[None], qr[None], cam, H, W)[0, 0].numpy()
    inner = cv2.erode(ok.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    diff = np.abs(cv - tt)[inner]
    grad = np.abs(np.gradient(tex)).max()  # intensity per px
    assert diff.max() < 0.1 * grad + 1e-3, (diff.max(), grad)


def test_torch_warp_resolution_mask_and_gradients():
    cam = CAM.scaled(320, 180)
    qv, qr = _rotation(5)
    qv = qv[None].clone().requires_grad_(True)
    small = torch.rand(1, 3, 45, 80)
    out, mask = warp_torch(small, output_K(cam, 1.0, 80, 45), qv, qr[None], cam, 45, 80, return_mask=True)
    assert out.shape == (1, 3, 45, 80) and mask.shape == (1, 1, 45, 80)
    assert 0.5 < mask.mean().item() <= 1.0
    out.sum().backward()
    assert torch.isfinite(qv.grad).all() and qv.grad.abs().sum() > 0


def test_grid_checks_shape():
    c = coarse_source_map(PIN, output_K(PIN, 1.0), *_rotation(), width=640, height=360)[0]
    assert c.shape == (math.ceil(359.5 / 16) + 1, math.ceil(639.5 / 16) + 1, 2)
    with pytest.raises(ValueError, match="coarse map"):
        CoarseGrid(640, 400, 16, c)


def test_opencv_ring_buffers_rotate():
    """Float maps are written into ``ring`` rotating buffers: frame k and k + ring share storage."""
    qv, qr = _rotation()
    cam = CAM.scaled(320, 180)
    grids = list(iter_grids(cam, output_K(cam, 1.1), qv.expand(4, 4), qr.expand(4, -1, -1), width=320, height=180))
    b = OpenCVBackend(ring=3)
    maps = [b.prepare(g) for g in grids]
    assert np.shares_memory(maps[0].luma[0], maps[3].luma[0]) and not np.shares_memory(maps[0].luma[0], maps[1].luma[0])
    assert np.array_equal(maps[3].dense(), maps_from_grid(grids[3]).dense())
    fixed = OpenCVBackend(fixed_point=True, ring=3)
    assert fixed.prepare(grids[0]).luma[1] is not None  # fixed point: convertMaps' own arrays, no ring

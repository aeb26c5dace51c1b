"""The warp backends: the native kernel (fwstab.warp._kernel, C) gives the same pixels as the OpenCV backend's
dense maps + cv2.remap, its SIMD and scalar paths identical, borders, NaN, strided planes, argument checks;
one interface for both, and the warp.kernel choice."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from fwstab.errors import InputError
from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO, PinholeCamera
from fwstab.geometry.quaternion import quat_from_euler
from fwstab.warp.backends import (
    NativeBackend,
    OpenCVBackend,
    PreparedWarp,
    native,
    opencv,
    prepare_stream,
    resolve_backend,
    resolve_kernel,
)
from fwstab.warp.backends.native import NativeMaps, warp_planes
from fwstab.warp.core import output_K
from fwstab.warp.grid import CoarseGrid, GridOptions, auto_step, coarse_source_map, iter_grids

needs_kernel = pytest.mark.skipif(not native.available(), reason="fwstab.warp._kernel is not built (no C compiler)")
torch.set_num_threads(1)
CAM = WALKSNAIL_AVATAR_PRO  # 1920x1080 OpenCV fisheye
PIN = PinholeCamera(width=330, height=186, fx=200.0, fy=200.0, cx=164.5, cy=92.5, dist=(-0.05, 0.01, 0, 0, 0))


def _rotation(scale: float = 1.0, virtual=(0.01, -0.02, 0.015)):
    s = torch.linspace(-0.5, 0.5, 17, dtype=torch.float64)
    qr = quat_from_euler(0.02 + 0.08 * s * scale, -0.01 + 0.05 * s * scale, 0.03 * s * scale)
    qv = quat_from_euler(*(torch.tensor(v, dtype=torch.float64) for v in virtual))
    return qv, qr


def _planes(W: int, H: int, seed: int = 0):
    """A textured 4:2:0 frame: smooth gradients + sharp edges + noise (every interpolation case)."""
    g = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    Y = 128 + 50 * np.sin(xx / 9.0) * np.cos(yy / 7.0) + 40 * ((xx // 23 + yy // 17) % 2) + g.normal(0, 8, (H, W))
    Y = np.clip(Y, 0, 255).astype(np.uint8)
    U = cv2.resize(Y, ((W + 1) // 2, (H + 1) // 2), interpolation=cv2.INTER_AREA)
    V = (255 - U).astype(np.uint8)
    return Y, U, V


def _maps(cam, W, H, zoom=1.1, **rot):
    qv, qr = _rotation(**rot)
    step = auto_step(W)
    coarse = coarse_source_map(cam, output_K(cam, zoom, W, H), qv, qr, width=W, height=H, step=step)[0]
    return coarse, step


def _native(coarse, W, H, step) -> NativeMaps:
    return NativeBackend().prepare(CoarseGrid(W, H, step, coarse))


def _bilinear(plane: np.ndarray, dense: np.ndarray, border: int) -> np.ndarray:
    """Exact bilinear sampling on the 1/32 px grid (the kernel's definition), in numpy: the source point
    rounded to 1/32 px, weights ``(32 - f) / 32``, taps outside the plane taking ``border``."""
    H, W = plane.shape
    iu, iv = (np.rint(dense[..., k].astype(np.float64) * 32).astype(np.int64) for k in (0, 1))
    xs, ys, fx, fy = iu >> 5, iv >> 5, iu & 31, iv & 31
    P = np.pad(plane.astype(np.int64), 2, constant_values=border)

    def tap(x, y):
        return P[np.clip(y + 2, 0, H + 3), np.clip(x + 2, 0, W + 3)]

    acc = (
        tap(xs, ys) * (32 - fx) * (32 - fy)
        + tap(xs + 1, ys) * fx * (32 - fy)
        + tap(xs, ys + 1) * (32 - fx) * fy
        + tap(xs + 1, ys + 1) * fx * fy
    )
    return ((acc + 512) >> 10).astype(np.uint8)


@needs_kernel
@pytest.mark.parametrize(
    ("cam", "zoom", "virtual"),
    [(CAM, 1.1, (0.01, -0.02, 0.015)), (PIN, 1.0, (0.01, -0.02, 0.015)), (PIN, 0.8, (0.2, 0.1, -0.3))],
    ids=["fisheye-1080p", "pinhole-330x186", "pinhole-borders"],
)
def test_native_matches_dense_maps(cam, zoom, virtual):
    """The kernel samples where the dense float maps (the grid bilinearly interpolated by cv2.resize) point:
    against exact bilinear sampling at those points only a few pixels in 10^4 differ (the 1/32 px rounding of
    two float interpolations: one step on this noisy texture is up to 3 grey levels); against cv2.remap, which
    rounds its bilinear weights, within 3 levels, mean well under one. Where the output leaves the source,
    both show the border value (the third case: zoomed out and rotated)."""
    W, H = cam.width, cam.height
    coarse, step = _maps(cam, W, H, zoom, virtual=virtual)
    planes = _planes(W, H)
    dense = opencv.maps_from_grid(CoarseGrid(W, H, step, coarse))
    ref = opencv.warp_yuv420(planes, dense)
    out = native.warp_yuv420(planes, _native(coarse, W, H, step))
    for k, (p, r, o, border) in enumerate(zip(planes, ref, out, (16, 128, 128), strict=True)):
        m = np.ascontiguousarray((dense.luma if k == 0 else dense.chroma)[0])
        exact = np.abs(_bilinear(p, m, border).astype(int) - o.astype(int))
        assert exact.max() <= 3 and (exact > 0).mean() < 1e-3, (exact.max(), (exact > 0).mean())
        d = np.abs(r.astype(int) - o.astype(int))
        assert d.max() <= 3 and d.mean() < 0.25, (d.max(), d.mean())
        assert (o == border).mean() == pytest.approx((r == border).mean(), abs=0.01)
    if virtual[0] == 0.2:  # the border case really has borders
        assert (out[0] == 16).mean() > 0.1


@needs_kernel
def test_native_differs_when_the_map_does():
    """The comparison above can fail: half a pixel of shift in the grid changes the output."""
    W, H = PIN.width, PIN.height
    coarse, step = _maps(PIN, W, H)
    planes = _planes(W, H)
    a = native.warp_yuv420(planes, _native(coarse, W, H, step))
    b = native.warp_yuv420(planes, _native(coarse + np.float32([0.5, 0.0]), W, H, step))
    assert np.abs(a[0].astype(int) - b[0].astype(int)).max() > 20


@needs_kernel
def test_simd_and_scalar_paths_are_identical():
    if native.isa() != "avx2":
        pytest.skip("no AVX2 on this CPU: only the scalar path runs")
    for cam, zoom in ((CAM, 1.1), (PIN, 0.8)):
        W, H = cam.width, cam.height
        coarse, step = _maps(cam, W, H, zoom)
        Y, _, _ = _planes(W, H)
        a, b = np.zeros_like(Y), np.zeros_like(Y)
        warp_planes((Y,), (a,), coarse, step, (16,), simd=True)
        warp_planes((Y,), (b,), coarse, step, (16,), simd=False)
        assert np.array_equal(a, b)


def _affine_grid(w: int, h: int, spacing: int, a: float, b: float, c: float, d: float, tx: float, ty: float):
    """The kernel's grid of the affine source map (u, v) = (a x + b y + tx, c x + d y + ty)."""
    hc, wc = -(-(h - 0.5) // spacing) + 2, -(-(w - 0.5) // spacing) + 2
    x, y = np.meshgrid(np.arange(int(wc)) * spacing - 0.5, np.arange(int(hc)) * spacing - 0.5)
    return np.ascontiguousarray(np.stack([a * x + b * y + tx, c * x + d * y + ty], -1).astype(np.float32))


@needs_kernel
@pytest.mark.parametrize("spacing", [8, 6])
@pytest.mark.parametrize(
    "affine",
    [
        (1.0, 0.0, 0.0, 1.0, 0.37, 0.81),  # taps on one row pair, up to the right and bottom edges
        (0.74, -0.03, 0.12, 0.74, 9.3, -2.2),  # zoomed in, rolled: 8 pixels' taps span two row pairs
        (0.62, 0.09, -0.14, 0.62, 30.1, 40.7),  # the other roll direction
        (2.1, 0.0, 0.05, 2.1, -3.0, 1.4),  # zoomed out: 8 pixels' taps wider than 16 bytes
        (-0.9, 0.0, 0.0, 0.9, 190.6, 3.3),  # mirrored: the leftmost tap is the last pixel's
        (1.93, 0.0, 0.0, 1.0, -1.0, 0.2),  # 8 pixels' taps just within 16 bytes
        (0.7, -0.4, 0.4, 0.7, 60.2, -20.5),  # rolled 30 deg: taps on more than three rows
    ],
    ids=["one-row-pair", "two-row-pairs", "roll-other-way", "wide", "mirrored", "span-15", "steep"],
)
def test_simd_paths_match_scalar_on_affine_maps(affine, spacing):
    """Each way the SIMD path reads its taps (row loads + shuffles, gathers, the scalar fall-back at the
    border) gives the scalar path's pixels exactly, on odd-sized planes whose maps, shifted a little at a time,
    reach every edge."""
    if native.isa() != "avx2":
        pytest.skip("no AVX2 on this CPU: only the scalar path runs")
    g = np.random.default_rng(3)
    src = g.integers(0, 256, (77, 203), dtype=np.uint8)
    *m, tx, ty = affine
    for k in range(16):
        grid = _affine_grid(203, 77, spacing, *m, tx + 0.73 * k, ty + 0.41 * k)
        a, b = np.zeros_like(src), np.zeros_like(src)
        warp_planes((src,), (a,), grid, spacing, (16,), simd=True)
        warp_planes((src,), (b,), grid, spacing, (16,), simd=False)
        assert np.array_equal(a, b), (k, np.argwhere(a != b)[:5])
        assert (a != 16).mean() > 0.1  # the map samples the source, not only the border


@needs_kernel
def test_simd_matches_scalar_on_random_maps():
    """Seeded random planes (4 px wide and up), output sizes, spacings and rotated, zoomed, shifted maps with node
    noise (not affine between nodes) and an occasional NaN node: the SIMD path gives the scalar path's pixels."""
    if native.isa() != "avx2":
        pytest.skip("no AVX2 on this CPU: only the scalar path runs")
    g = np.random.default_rng(11)
    for _ in range(400):
        ws, hs, w, h = (int(g.integers(lo, hi)) for lo, hi in ((4, 300), (2, 60), (1, 300), (1, 60)))
        spacing = int(g.choice([8, 16, 24, 6, 3]))
        th, z = g.normal(0, 0.1), g.uniform(0.5, 2.5)
        m = (np.cos(th) / z, -np.sin(th) / z, np.sin(th) / z, np.cos(th) / z)
        grid = _affine_grid(w, h, spacing, *m, g.uniform(-20, ws / 2), g.uniform(-10, hs / 2))
        grid += g.normal(0, 0.3, grid.shape).astype(np.float32)
        if g.random() < 0.1:
            grid[g.integers(0, grid.shape[0]), g.integers(0, grid.shape[1])] = np.nan
        src = g.integers(0, 256, (hs, ws), dtype=np.uint8)
        a, b = np.zeros((h, w), np.uint8), np.zeros((h, w), np.uint8)
        warp_planes((src,), (a,), grid, spacing, (16,), simd=True)
        warp_planes((src,), (b,), grid, spacing, (16,), simd=False)
        assert np.array_equal(a, b), (ws, hs, w, h, spacing, np.argwhere(a != b)[:3])


@needs_kernel
def test_identity_grid_is_exact_and_constant_shift():
    """A grid of the pixel centres themselves copies the plane; a shift of (+1, +2) px moves it."""
    H, W, s = 40, 52, 4
    Y = np.random.default_rng(1).integers(0, 256, (H, W), dtype=np.uint8)
    gx, gy = np.meshgrid(np.arange(W // s + 2) * s - 0.5, np.arange(H // s + 2) * s - 0.5)
    grid = np.stack([gx, gy], -1).astype(np.float32)
    out = np.zeros_like(Y)
    warp_planes((Y,), (out,), grid, s, (0,))
    assert np.array_equal(out, Y)
    warp_planes((Y,), (out,), grid + np.float32([1.0, 2.0]), s, (7,))
    assert np.array_equal(out[:-2, :-1], Y[2:, 1:])
    assert (out[-2:, :] == 7).all() and (out[:, -1] == 7).all()
    # a quarter pixel right: the average of neighbours weighted 3:1 (to the rounding of 1/32 px weights)
    warp_planes((Y,), (out,), grid + np.float32([0.25, 0.0]), s, (0,))
    expect = (Y[:, :-1].astype(int) * 3 + Y[:, 1:]) / 4
    assert np.abs(out[:, :-1] - expect).max() <= 0.5 + 1e-9


@needs_kernel
def test_nan_and_far_points_take_the_border():
    H, W, s = 24, 32, 8
    Y = np.full((H, W), 200, np.uint8)
    gx, gy = np.meshgrid(np.arange(W // s + 2) * s - 0.5, np.arange(H // s + 2) * s - 0.5)
    grid = np.stack([gx, gy], -1).astype(np.float32)
    grid[:, :2] = np.nan  # the left columns' points are NaN
    grid[-1, -1] = 1e30
    out = np.zeros_like(Y)
    warp_planes((Y,), (out,), grid, s, (9,))
    assert (out[:, :8] == 9).all()  # every pixel interpolating a NaN node
    assert (out[:8, 16:24] == 200).all()


@needs_kernel
def test_strided_planes_and_shared_chroma_pass():
    """FFmpeg planes have a row stride larger than their width; U and V warped in one call equal each alone."""
    W, H = PIN.width, PIN.height
    coarse, step = _maps(PIN, W, H)
    m = _native(coarse, W, H, step)
    Y, U, V = _planes(W, H)
    padded = np.zeros((H, W + 40), np.uint8)
    padded[:, :W] = Y
    a, b = np.zeros_like(Y), np.zeros((H, W + 24), np.uint8)
    warp_planes((Y,), (a,), m.grid.luma, step, (16,))
    warp_planes((padded[:, :W],), (b[:, :W],), m.grid.luma, step, (16,))
    assert np.array_equal(a, b[:, :W]) and (b[:, W:] == 0).all()  # nothing written beyond the width
    u1, v1, u2, v2 = (np.zeros_like(U) for _ in range(4))
    warp_planes((U, V), (u1, v1), m.chroma, step // 2, (128, 128))
    warp_planes((U,), (u2,), m.chroma, step // 2, (128,))
    warp_planes((V,), (v2,), m.chroma, step // 2, (128,))
    assert np.array_equal(u1, u2) and np.array_equal(v1, v2)


@needs_kernel
def test_argument_checks():
    Y = np.zeros((20, 30), np.uint8)
    out = np.zeros((20, 30), np.uint8)
    grid = np.zeros((4, 5, 2), np.float32)
    with pytest.raises(ValueError, match="does not cover"):
        warp_planes((Y,), (out,), grid, 4, (0,))  # 4 x 5 nodes at 4 px cover 16 x 12, not 30 x 20
    grid = np.zeros((7, 9, 2), np.float32)
    with pytest.raises(ValueError, match="uint8"):
        warp_planes((Y.astype(np.float32),), (out,), grid, 4, (0,))
    with pytest.raises(ValueError, match="one shape"):
        warp_planes((Y, Y[:10]), (out, out.copy()), grid, 4, (0, 0))
    with pytest.raises(ValueError, match="as many"):
        warp_planes((Y,), (out,), grid, 4, (0, 0))
    with pytest.raises(ValueError, match="its source"):
        warp_planes((Y,), (Y,), grid, 4, (0,))
    with pytest.raises(ValueError, match="spacing"):
        warp_planes((Y,), (out,), grid, 0, (0,))
    with pytest.raises(ValueError, match="coarse map"):
        CoarseGrid(640, 360, 16, grid)
    with pytest.raises(ValueError, match="read-only"):
        ro = np.zeros((20, 30), np.uint8)
        ro.flags.writeable = False
        warp_planes((Y,), (ro,), grid, 4, (0,))


@needs_kernel
def test_kernel_refuses_empty_sources_and_copies_its_arguments():
    """An empty source plane is refused (it once read out of bounds); a border whose ``__index__`` empties the
    caller's lists mid-call cannot pull the planes from under the kernel (it works on its own tuples)."""
    from fwstab.warp import _kernel

    grid = np.zeros((2, 2, 2), np.float32)
    for shape in ((10, 0), (0, 10)):
        with pytest.raises(ValueError, match="non-empty"):
            _kernel.warp([np.zeros(shape, np.uint8)], [np.zeros((4, 4), np.uint8)], grid, 4, [7], False)
    with pytest.raises(ValueError, match="spacing must be <="):
        _kernel.warp([np.zeros((4, 4), np.uint8)], [np.zeros((4, 4), np.uint8)], grid, 2**30, [7])

    class Evil:
        def __init__(self, *lists):
            self.lists = lists

        def __index__(self) -> int:
            for x in self.lists:
                x.clear()
            return 7

    srcs, dsts = [np.full((8, 8), 50, np.uint8)], [np.zeros((8, 8), np.uint8)]
    keep = dsts[0]
    borders: list = []
    borders.append(Evil(srcs, dsts, borders))
    gx, gy = np.meshgrid(np.arange(3) * 4 - 0.5, np.arange(3) * 4 - 0.5)
    _kernel.warp(srcs, dsts, np.stack([gx + 100, gy], -1).astype(np.float32), 4, borders)
    assert (keep == 7).all()  # all outside: the border value, computed on the kernel's own copies


@needs_kernel
def test_both_backends_behind_one_interface():
    """The same grids through either backend: the native kernel's grids are the ones the OpenCV backend
    upsamples (its dense maps, bit for bit), and both warp a frame through ``PreparedWarp`` alike."""
    cam = CAM.scaled(320, 180)
    qv, qr = _rotation()
    K = output_K(cam, 1.2)
    grids = list(
        iter_grids(
            cam,
            K,
            qv[None].expand(3, 4),
            qr[None].expand(3, -1, -1),
            width=320,
            height=180,
            options=GridOptions(step=4, batch=2),
        )
    )
    ocv, nat = OpenCVBackend(), NativeBackend()
    dense = list(prepare_stream(ocv, grids))
    coarse = list(prepare_stream(nat, grids))
    assert len(coarse) == 3 and all(isinstance(m, PreparedWarp) and m.backend is nat for m in coarse)
    check = opencv.maps_from_grid(coarse[2].prepared.grid)
    assert np.array_equal(check.dense(), dense[2].prepared.dense())
    assert np.array_equal(check.dense("chroma"), dense[2].prepared.dense("chroma"))
    assert np.array_equal(coarse[2].prepared.chroma, grids[2].chroma())
    planes = _planes(320, 180)
    for m in (dense[1], coarse[1]):
        out = tuple(np.zeros_like(p) for p in planes)
        res = m.warp_yuv420(planes, out=out, border=(0, 128, 128))
        assert all(r is o for r, o in zip(res, out, strict=True))
        direct = m.backend.warp_yuv420(planes, m.prepared, border=(0, 128, 128))
        assert all(np.array_equal(x, y) for x, y in zip(res, direct, strict=True))
    a = dense[1].warp_yuv420(planes)
    b = coarse[1].warp_yuv420(planes)
    assert max(np.abs(x.astype(int) - y.astype(int)).max() for x, y in zip(a, b, strict=True)) <= 3


@needs_kernel
def test_resolve_kernel():
    assert resolve_kernel("opencv") == ("opencv", None)
    assert resolve_kernel("native") == ("native", None)
    kind, note = resolve_kernel("auto")
    assert (kind, note) == ("native", None) if native.isa() == "avx2" else (kind == "opencv" and "AVX2" in note)
    with pytest.raises(InputError, match=r"warp.kernel must be one of auto, native, opencv, got 'nativ'"):
        resolve_kernel("nativ")


def test_resolve_backend():
    b, note = resolve_backend("opencv", fixed_point=True, ring=4)
    assert isinstance(b, OpenCVBackend) and b.name == "opencv" and b.fixed_point and b.ring == 4 and note is None
    kind, _ = resolve_kernel("auto")
    assert resolve_backend("auto")[0].name == kind
    with pytest.raises(InputError, match=r"warp\.kernel must be one of"):
        resolve_backend("cuda")


def test_resolve_kernel_without_the_build(monkeypatch):
    monkeypatch.setattr(native, "_kernel", None)
    monkeypatch.setattr(native, "_IMPORT_ERROR", "No module named 'fwstab.warp._kernel'")
    kind, note = resolve_kernel("auto")
    assert kind == "opencv" and "not built" in note
    with pytest.raises(InputError, match=r"warp\.kernel=native: the compiled kernel .*No module named"):
        resolve_kernel("native")
    b, note = resolve_backend("auto")
    assert isinstance(b, OpenCVBackend) and "not built" in note

"""The warp's map on numpy arrays (the stabilize path) and on torch tensors (the losses, training) is one
implementation: the same source pixels to 1e-12 (relative) in float64, the kind it was given back."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO, PinholeCamera
from fwstab.geometry.rotations import qexp
from fwstab.warp.core import OutputLens, interp_rows, output_K, output_rays, output_to_source, source_to_output
from fwstab.warp.grid import lagrange_apply, lagrange_matrix, upsample2

CAMS = {
    "fisheye": WALKSNAIL_AVATAR_PRO.scaled(640, 360),
    "pinhole": PinholeCamera(640, 360, 330.0, 330.0, 319.5, 179.5, dist=(-0.05, 0.01, 0.001, 0.0, 0.0)),
}


def _frames(n: int = 6, rows: int = 17, seed: int = 0):
    rng = np.random.default_rng(seed)
    qv = qexp(rng.normal(size=(n, 3)) * 0.05)
    sweep = np.linspace(-0.5, 0.5, rows)[None, :, None] * rng.normal(size=(n, 1, 3)) * 0.1
    qr = qexp(rng.normal(size=(n, 1, 3)) * 0.05 + sweep)
    return qv, qr


def _t(*a):
    return [torch.as_tensor(np.ascontiguousarray(x)) for x in a]


@pytest.mark.parametrize("cam", list(CAMS))
@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"secant": True, "extrapolate_rows": True},
        {"lens": 0.4},
        {"rows0": True},
    ],
)
def test_output_to_source_agrees(cam, kw):
    camera = CAMS[cam]
    qv, qr = _frames()
    K = output_K(camera, np.array([1.0, 1.05, 1.1, 1.2, 1.3, 1.15]))
    p = np.random.default_rng(1).uniform(-20.0, 660.0, size=(6, 300, 2))
    kw = dict(kw)
    if "lens" in kw:
        kw["lens"] = OutputLens(camera, kw["lens"])
    if kw.pop("rows0", False):
        kw["rows0"] = np.random.default_rng(2).uniform(0, 359, size=(6, 300))
    a = output_to_source(p, K, qv, qr, camera, 4, **kw)
    targs = {k: torch.as_tensor(v) if isinstance(v, np.ndarray) else v for k, v in kw.items()}
    b = output_to_source(*_t(p, K, qv, qr), camera, 4, **targs)
    assert isinstance(a, np.ndarray) and a.dtype == np.float64 and isinstance(b, torch.Tensor)
    np.testing.assert_allclose(a, b.numpy(), rtol=1e-12, atol=1e-10)
    one = output_to_source(p, K, qv, qr[:, 8:9], camera, **{k: v for k, v in kw.items() if k == "lens"})
    assert one.shape == (6, 300, 2) and np.isfinite(one).all()  # the global-shutter branch


def test_output_to_source_float32_stays_within_float32_rounding():
    """In float32 (the coarse maps') numpy and torch round their ``atan2`` and 3x3 products differently: the
    points differ by a few float32 ulps (< 3e-4 px at 640 px), never more."""
    camera = CAMS["fisheye"]
    qv, qr = _frames()
    K = output_K(camera, np.full(6, 1.1))
    p = np.random.default_rng(1).uniform(0.0, 640.0, size=(1, 2000, 2))
    a = output_to_source(p, K, qv, qr, camera, 4, secant=True, extrapolate_rows=True, dtype=np.float32)
    b = output_to_source(*_t(p, K, qv, qr), camera, 4, secant=True, extrapolate_rows=True, dtype=torch.float32)
    assert a.dtype == np.float32 and np.abs(a - b.numpy()).max() < 3e-4


def test_interp_rows_rays_and_inverse_agree():
    camera = CAMS["fisheye"]
    qv, qr = _frames()
    y = np.random.default_rng(3).uniform(-10.0, 370.0, size=(6, 50))
    np.testing.assert_allclose(interp_rows(qr, y, 360), interp_rows(*_t(qr, y), 360).numpy(), rtol=0, atol=1e-15)
    K = output_K(camera, 1.1)
    pix = np.random.default_rng(4).uniform(0.0, 640.0, size=(6, 50, 2))
    lens = OutputLens(camera, 0.3)
    a, b = output_rays(pix, K, lens), output_rays(*_t(pix, K), lens)
    np.testing.assert_allclose(a, b.numpy(), rtol=0, atol=1e-14)
    back = source_to_output(pix, camera, qr, qv, K)
    np.testing.assert_allclose(back, source_to_output(*_t(pix), camera, *_t(qr, qv, K)).numpy(), rtol=1e-12)


def test_output_K_kind_follows_its_zoom():
    cam = CAMS["pinhole"]
    assert isinstance(output_K(cam, 1.2), np.ndarray) and output_K(cam, 1.2).dtype == np.float64
    assert isinstance(output_K(cam, torch.tensor([1.0, 1.2], dtype=torch.float64)), torch.Tensor)
    assert output_K(cam, 1.0, dtype=torch.float32).dtype == torch.float32
    np.testing.assert_array_equal(
        output_K(cam, np.array([1.0, 1.2])), output_K(cam, torch.tensor([1.0, 1.2], dtype=torch.float64)).numpy()
    )


def test_upsample2_is_torchs_bilinear_align_corners():
    """The two-level grid's landing-row interpolation: the same float32 bits as ``interpolate``."""
    a = np.random.default_rng(5).uniform(0, 1000, size=(3, 9, 14)).astype(np.float32)
    ref = torch.nn.functional.interpolate(
        torch.as_tensor(a)[:, None], size=(17, 27), mode="bilinear", align_corners=True
    )
    np.testing.assert_array_equal(upsample2(a, 17, 27), ref[:, 0].numpy())
    np.testing.assert_array_equal(upsample2(a, 16, 26), ref[:, 0, :16, :26].numpy())


def test_lagrange_apply_is_the_matrix_product():
    """The sparse grid's interpolation, four weights a row element by element (no BLAS), is ``lagrange_matrix @``."""
    rng = np.random.default_rng(6)
    for axis, n, factor in ((1, 69, 4), (2, 121, 4), (2, 133, 5)):
        m = lagrange_matrix(n, factor)
        shape = [3, 21, 34, 2]
        shape[axis] = m.shape[1]
        g = rng.normal(size=shape) * 500.0
        want = np.moveaxis(np.tensordot(m, np.moveaxis(g, axis, 0), 1), 0, axis)
        np.testing.assert_allclose(lagrange_apply(g, n, factor, axis=axis), want, rtol=1e-13, atol=1e-10)

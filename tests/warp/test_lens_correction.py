"""warp.lens_correction: 1 = rectilinear output, 0 = the input's own projection, a blend between."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fwstab.errors import InputError
from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO, PinholeCamera
from fwstab.warp.core import OutputLens, output_K, output_lens, output_rays, output_to_source
from fwstab.warp.zoom import required_zoom

torch.set_num_threads(1)
FISH = WALKSNAIL_AVATAR_PRO.scaled(320, 180)
BARREL = PinholeCamera(320, 180, 200.0, 200.0, 162.0, 88.0, dist=(-0.25, 0.05, 0.0, 0.0, 0.0))
ID = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=torch.float64)


def _pixels(w: int = 320, h: int = 180, step: float = 7.0) -> torch.Tensor:
    xs = torch.arange(0, w, step, dtype=torch.float64)
    ys = torch.arange(0, h, step, dtype=torch.float64)
    return torch.stack(torch.meshgrid(xs, ys, indexing="xy"), -1).reshape(-1, 2)


@pytest.mark.parametrize("cam", [FISH, BARREL], ids=["fisheye", "barrel-pinhole"])
def test_no_correction_keeps_the_input_projection(cam):
    """A still camera at zoom 1 with lens_correction 0 is the identity warp, up to the principal point's shift
    to the output centre; with 1 it is the rectilinear output; near 1 it tends to it."""
    p = _pixels()
    K = output_K(cam, 1.0)
    shift = torch.tensor([cam.cx - 159.5, cam.cy - 89.5], dtype=torch.float64)
    src0 = output_to_source(p, K, ID, ID[None], cam, lens=OutputLens(cam, 0.0))
    assert (src0 - (p + shift)).norm(dim=-1).max() < 1e-9
    rect = output_to_source(p, K, ID, ID[None], cam)
    near = output_to_source(p, K, ID, ID[None], cam, lens=OutputLens(cam, 1 - 1e-7))
    assert (near - rect).norm(dim=-1).max() < 1e-3
    # in between: the source radius of each output pixel lies between the two ends
    c = torch.tensor([cam.cx, cam.cy], dtype=torch.float64)
    half = output_to_source(p, K, ID, ID[None], cam, lens=OutputLens(cam, 0.5))
    r0, r5, r1 = ((x - c).norm(dim=-1) for x in (src0, half, rect))
    far = (r1 - r0).abs() > 1.0
    assert far.sum() > 100
    assert ((r5[far] - r0[far]) * (r1[far] - r5[far]) > 0).all()


def test_rays_are_unit_and_match_the_rectilinear_ones_on_the_axis():
    K = output_K(FISH, 1.3)
    p = torch.tensor([[159.5, 89.5], [0.0, 0.0], [319.0, 179.0]], dtype=torch.float64)
    for c in (0.0, 0.3, 1.0):
        r = output_rays(p, K, output_lens(FISH, c))
        np.testing.assert_allclose(r.norm(dim=-1).numpy(), 1.0, atol=1e-12)
        np.testing.assert_allclose(r[0].numpy(), [0.0, 0.0, 1.0], atol=1e-12)


def test_the_zoom_that_fills_the_frame_follows_the_projection():
    """Still camera, principal point at the centre (the output is centred on it): with the input's own
    projection the smallest zoom keeping the crop inside is exactly 1 (the border maps onto the border).
    This lens's distorted radius is below tan(theta), so the rectilinear view at the same focal length is
    narrower and could zoom out (0.874); blends lie in between, in order."""
    from dataclasses import replace

    cam = replace(FISH, cx=159.5, cy=89.5)
    n = 2
    qv, qr = np.tile(ID.numpy(), (n, 1)), np.tile(ID.numpy(), (n, 3, 1))
    z = {c: required_zoom(cam, qv, qr, min_zoom=0.5, lens=output_lens(cam, c))[0][0] for c in (0.0, 0.2, 0.5, 1.0)}
    assert z[0.0] == pytest.approx(1.0, abs=2e-4)
    assert z[1.0] == pytest.approx(0.874, abs=2e-3)
    assert z[1.0] < z[0.5] < z[0.2] < z[0.0]


def test_bad_amounts_are_refused():
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        output_lens(FISH, 1.5)
    with pytest.raises(ValueError):
        OutputLens(FISH, 1.0)  # 1 is the rectilinear output: no object
    assert output_lens(FISH, 1.0) is None
    from fwstab.stabilize.options import WarpOptions

    with pytest.raises(InputError, match="lens_correction must be in"):
        WarpOptions(lens_correction=-0.1)  # refused with the options, before any input is read

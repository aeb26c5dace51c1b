"""Flow-consistency loss: the stabilized video's background flow should vanish (paper 3.4 (4), SPEC 6).

Conventions: ``flow_fwd (B, T-1, 2, h, w)`` is the optical flow ``(u, v)`` in pixels of the flow resolution
from frame ``t`` to frame ``t + 1`` (SPEC 2); ``flow_bwd (B, T-1, 2, h, w)`` the flow from frame ``t + 1``
back to frame ``t``, on frame ``t + 1``'s pixels; ``fg_mask (B, T-1, h, w)`` in [0, 1] marks moving
foreground in frame ``t`` (1 = moving, optional); ``v (B, T, 4)`` virtual orientation per frame;
``q_rows (B, T, R, 4)`` real orientation at ``R`` rows spread evenly top to bottom; unit camera-to-world
quaternions ``(w, x, y, z)``, batch first. ``camera`` is the source lens at any resolution: it is rescaled to
the flow's ``w x h`` (:meth:`CameraModel.scaled`) when it differs. ``K_out`` is the output's pinhole matrix
at any resolution (default :func:`fwstab.warp.core.output_K` of the flow-resolution camera, zoom 1): the
result is divided by its focal lengths, so it does not depend on the output resolution.

What is computed, for each pair ``(t, t+1)`` and each pixel centre ``x`` of frame ``t`` (the flow grid):

- ``y = x + F_fwd(x)``, the same scene point in frame ``t + 1``;
- ``o_t(p) = source_to_output(p, frame t)`` maps a source pixel of frame ``t`` into the stabilized output
  (its own row's real orientation, then the virtual camera ``v_t``, then ``K_out``);
- stabilized forward flow ``S_f(x) = o_{t+1}(y) - o_t(x)``: how far the point moves in the output;
- the backward flow sampled at ``y`` (bilinear ``grid_sample``, pixel-centre coordinates,
  ``align_corners=True``): ``z = y + F_bwd(y)``, back in frame ``t``; stabilized backward flow
  ``S_b(x) = o_t(z) - o_{t+1}(y)``;
- both divided component-wise by the output focal lengths ``(fx, fy)`` of ``K_out`` (normalised image
  plane units, ~radians near the centre): scale-free.

With ``m(x) = (1 - fg_mask(x)) * [y inside frame t+1]`` (pixels whose match leaves the frame are ignored)::

    L_t = sum_x m |S_f(x)| / sum_x m  +  fb_weight * sum_x m |S_f(x) + S_b(x)| / sum_x m
    L   = mean_{b, t} L_t

``|.|`` is the Euclidean norm (end-point error), computed as ``sqrt(|.|^2 + 1e-18)`` so its gradient is
finite at zero. The first term is the paper's masked stabilized-flow magnitude; the second the end-point
error between ``S_f`` and ``-S_b`` (forward/backward consistency, large in occlusions and where the raw
flow is wrong). Both use the same background weight, so a masked region contributes nothing. A perfectly
stabilized pair (virtual orientation the same for both frames, flow the true rotational flow) gives 0 up to
interpolation error; ``v`` following the real camera gives the raw flow's magnitude.
"""

from __future__ import annotations

import torch

from fwstab.geometry.camera import CameraModel
from fwstab.losses._sampling import pixel_grid, sample_pixels
from fwstab.warp.core import output_K, source_to_output

Tensor = torch.Tensor

_EPS_SQ = 1e-18


def _norm(x: Tensor) -> Tensor:
    return torch.sqrt((x * x).sum(-1) + _EPS_SQ)


def stabilized_flows(
    flow_fwd: Tensor,
    flow_bwd: Tensor,
    v: Tensor,
    q_rows: Tensor,
    camera: CameraModel,
    K_out: Tensor | None = None,
) -> tuple[Tensor, Tensor, Tensor]:
    """``(S_f, S_b, valid)``: stabilized forward and backward flow ``(B, T-1, h, w, 2)`` in normalised
    output units (divided by ``K_out``'s focal lengths) and the in-frame mask ``(B, T-1, h, w)`` (module)."""
    *lead, two, h, w = flow_fwd.shape
    if two != 2 or flow_bwd.shape != flow_fwd.shape:
        raise ValueError(
            f"flows must be (..., 2, h, w) of one shape, got {tuple(flow_fwd.shape)}, {tuple(flow_bwd.shape)}"
        )
    dtype, device = v.dtype, v.device
    cam = camera if (camera.width, camera.height) == (w, h) else camera.scaled(w, h)
    K = torch.as_tensor(output_K(cam, 1.0) if K_out is None else K_out).to(dtype=dtype, device=device)
    ff = flow_fwd.to(dtype).movedim(-3, -1)  # (..., h, w, 2)
    x = pixel_grid(h, w, dtype, device).expand_as(ff)
    y = x + ff
    fb = flow_bwd.to(dtype).reshape(-1, 2, h, w)
    b, valid = sample_pixels(fb, y.reshape(-1, h, w, 2))
    z = y + b.reshape(*lead, 2, h, w).movedim(-3, -1)
    valid = valid.reshape(*lead, h, w)

    def out(p: Tensor, frame: slice) -> Tensor:
        o = source_to_output(p.flatten(-3, -2), cam, q_rows[..., frame, :, :], v[..., frame, :], K)
        return o.unflatten(-2, (h, w))

    a, c = slice(0, -1), slice(1, None)
    o_x, o_y, o_z = out(x, a), out(y, c), out(z, a)
    f = torch.stack([K[..., 0, 0], K[..., 1, 1]], dim=-1)
    return (o_y - o_x) / f, (o_z - o_y) / f, valid


def flow_consistency_loss(
    flow_fwd: Tensor,
    flow_bwd: Tensor,
    v: Tensor,
    q_rows: Tensor,
    camera: CameraModel,
    K_out: Tensor | None = None,
    fg_mask: Tensor | None = None,
    fb_weight: float = 1.0,
) -> Tensor:
    """Masked stabilized-flow magnitude plus ``fb_weight`` times its forward/backward end-point error
    (scalar, mean over batch and frame pairs; module docstring)."""
    s_f, s_b, valid = stabilized_flows(flow_fwd, flow_bwd, v, q_rows, camera, K_out)
    m = valid.to(s_f.dtype)
    if fg_mask is not None:
        m = m * (1.0 - fg_mask.to(s_f.dtype))
    den = m.sum((-2, -1)).clamp_min(1e-12)
    mag = (m * _norm(s_f)).sum((-2, -1)) / den
    epe = (m * _norm(s_f + s_b)).sum((-2, -1)) / den
    return (mag + fb_weight * epe).mean()

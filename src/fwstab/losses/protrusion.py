"""Protrusion (boundary) loss: the crop window must stay inside the real frame (paper 3.4 (3), SPEC 6).

Conventions: ``v (B, T, 4)`` virtual orientation per frame; ``q_rows (B, T, R, 4)`` real orientation at
``R`` rows spread evenly from the top (row 0) to the bottom (row ``H - 1``) of each source frame (``R = 1``:
global shutter); unit camera-to-world quaternions ``(w, x, y, z)``, batch first. ``camera`` is the source
lens model (any resolution: the distances below are normalised). ``K_out`` is the pinhole matrix of the
output frame (default :func:`fwstab.warp.core.output_K` ``(camera, 1.0)``: the source size and focal length);
the output is ``2 cx + 1`` by ``2 cy + 1`` pixels (``K_out`` is centred, as ``output_K`` makes it).

Definition:

1. The *crop window* is the centred rectangle of the output frame with sides ``alpha`` times the frame's:
   its 4 corners and, for robustness (a fisheye bends straight edges outwards), its 4 edge midpoints, at
   ``(cx, cy) + (+-1 | 0) * alpha * (cx + 0.5, cy + 0.5)`` (the frame's edges are half a pixel beyond
   the outermost pixel centres).
2. For frame ``s`` these 8 points are mapped into the real frame ``s`` with
   :func:`fwstab.warp.core.output_to_source` (virtual orientation ``v_s``, the per-row real orientation with
   the rolling-shutter fixed point). With the source frame spanning ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``,
   a point's normalised distance is ``max(|x - (W-1)/2| / (W/2), |y - (H-1)/2| / (H/2)) - 1`` (negative
   inside, 0 on the edge, 1 = one half-width outside) and ``p_s`` is the largest over the 8 points
   (:func:`protrusion_distance`).
3. The loss looks ahead over ``i = 0..N`` (``N = horizon``) frames with Gaussian weights
   ``w_i = exp(-i^2 / (2 sigma^2))`` normalised over the ``i`` for which ``t + i < T`` (frames beyond the
   end of the sequence are dropped and the rest renormalised)::

       L = mean_{b, t} sum_i w_i ReLU(p_{t+i})^2 / alpha^2

   ``virtual_at="future"`` (default, as SPEC 6 states it) uses the virtual camera of frame ``t + i``
   against the real frame ``t + i``. ``virtual_at="current"`` uses the virtual camera of frame ``t`` against
   the real frames ``t + i`` (DeepFVS's look-ahead reading: the current window must also fit the coming
   real frames, which anticipates motion instead of only averaging per-frame penalties).

The ReLU makes the loss exactly zero while the window is inside (gradient 0) and quadratic outside. The
mapping is meaningful while the window's rays stay in front of the real camera (a pinhole source:
rotations well below 90 degrees minus the half field of view; a fisheye: up to its ``theta_max``).
"""

from __future__ import annotations

import torch

from fwstab.geometry.camera import CameraModel
from fwstab.geometry.quaternion import broadcast_shapes
from fwstab.warp.core import output_K, output_to_source

Tensor = torch.Tensor

#: the window's sample points in units of its half-sides: 4 corners then 4 edge midpoints
_UNIT_POINTS = ((-1, -1), (1, -1), (1, 1), (-1, 1), (0, -1), (1, 0), (0, 1), (-1, 0))


def crop_window_points(K_out: Tensor, alpha: float) -> Tensor:
    """Output-frame pixels ``(..., 8, 2)`` of the crop window's corners and edge midpoints (see module)."""
    cx, cy = K_out[..., 0, 2], K_out[..., 1, 2]
    unit = torch.tensor(_UNIT_POINTS, dtype=K_out.dtype, device=K_out.device)  # (8, 2)
    half = torch.stack([alpha * (cx + 0.5), alpha * (cy + 0.5)], dim=-1).unsqueeze(-2)
    centre = torch.stack([cx, cy], dim=-1).unsqueeze(-2)
    return centre + unit * half


def _default_K(camera: CameraModel, K_out: Tensor | None, like: Tensor) -> Tensor:
    if K_out is None:
        K_out = output_K(camera, 1.0, dtype=torch.float64)
    return K_out.to(dtype=like.dtype, device=like.device)


def protrusion_distance(
    v: Tensor, q_rows: Tensor, camera: CameraModel, alpha: float = 0.85, K_out: Tensor | None = None
) -> Tensor:
    """``p (...)``: the largest normalised distance outside the real frame of the crop window of
    ``v (..., 4)`` mapped with the real rows ``q_rows (..., R, 4)`` (negative: inside with that margin;
    module docstring, step 2)."""
    K = _default_K(camera, K_out, v)
    pts = crop_window_points(K, alpha)
    batch = broadcast_shapes(v.shape[:-1], q_rows.shape[:-2], pts.shape[:-2])
    pts = pts.expand(*batch, *pts.shape[-2:])
    src = output_to_source(pts, K, v, q_rows, camera)  # (..., 8, 2)
    W, H = camera.width, camera.height
    nx = (src[..., 0] - (W - 1) / 2.0).abs() / (W / 2.0)
    ny = (src[..., 1] - (H - 1) / 2.0).abs() / (H / 2.0)
    return torch.maximum(nx, ny).amax(dim=-1) - 1.0


def lookahead_weights(T: int, horizon: int, sigma: float, dtype=torch.float64, device=None):
    """``(index (T, N+1) long, weight (T, N+1))``: frame ``t + i`` (clamped) and its Gaussian weight,
    normalised per ``t`` over the ``i`` with ``t + i < T`` (0 for the others)."""
    i = torch.arange(horizon + 1, device=device)
    t = torch.arange(T, device=device)
    idx = t[:, None] + i[None, :]
    valid = idx < T
    w = torch.exp(-(i.to(dtype) ** 2) / (2.0 * sigma * sigma))
    w = torch.where(valid, w[None, :], torch.zeros((), dtype=dtype, device=device))
    w = w / w.sum(-1, keepdim=True)
    return idx.clamp(max=T - 1), w


def protrusion_loss(
    v: Tensor,
    q_rows: Tensor,
    camera: CameraModel,
    alpha: float = 0.85,
    horizon: int = 10,
    sigma: float = 2.5,
    K_out: Tensor | None = None,
    virtual_at: str = "future",
) -> Tensor:
    """Gaussian look-ahead protrusion loss (scalar) for ``v (B, T, 4)``, ``q_rows (B, T, R, 4)`` (module)."""
    if virtual_at not in ("future", "current"):
        raise ValueError(f"virtual_at must be 'future' or 'current', got {virtual_at!r}")
    T = v.shape[-2]
    idx, w = lookahead_weights(T, horizon, sigma, dtype=v.dtype, device=v.device)  # (T, N+1)
    if virtual_at == "future":
        pen = torch.relu(protrusion_distance(v, q_rows, camera, alpha, K_out)) ** 2 / alpha**2  # (B, T)
        pen = pen[..., idx]  # (B, T, N+1): frame t + i
    else:
        rows = q_rows[..., idx, :, :]  # (B, T, N+1, R, 4)
        vv = v.unsqueeze(-2).expand(*v.shape[:-1], idx.shape[-1], 4)
        pen = torch.relu(protrusion_distance(vv, rows, camera, alpha, K_out)) ** 2 / alpha**2
    return (pen * w).sum(-1).mean()

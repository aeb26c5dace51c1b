"""Content-reconstruction loss: the stabilized frame, warped back, should reproduce the raw frame
(paper 3.4 (5), SPEC 6).

Conventions: ``frames (B, T, 3, h, w)`` float RGB in [0, 1]; ``v (B, T, 4)`` virtual orientation per
frame; ``q_rows (B, T, R, 4)`` real orientation at ``R`` rows spread evenly top to bottom; unit
camera-to-world quaternions ``(w, x, y, z)``, batch first. ``camera`` is the source lens at any resolution
(rescaled to the frames' ``w x h`` when it differs); ``K_out`` the output's centred pinhole matrix, whose
image is ``2 cx + 1`` by ``2 cy + 1`` pixels (default :func:`fwstab.warp.core.output_K` of the
frame-resolution camera, zoom 1: the frames' size). Images are sampled with bilinear ``grid_sample``,
``align_corners=True`` and pixel-centre coordinates (the centre of the top-left pixel is ``(0, 0)``, see
:mod:`fwstab.losses._sampling`).

What is computed, per frame:

1. stabilized frame ``S(p) = I(output_to_source(p))`` for every output pixel ``p``, valid where the source
   point lies inside the raw frame (:func:`warp_to_output`);
2. warped back ``I'(x) = S(source_to_output(x))`` for every raw pixel ``x``; valid where that output point
   lies inside the output frame and all four bilinear neighbours of ``S`` there are valid (the mask of step 1
   sampled bilinearly is > 0.999);
3. invalid pixels of ``I'`` are filled with ``I`` (they then agree exactly, so SSIM windows and gradient
   stencils that straddle the border see only the valid differences), and with the valid mask ``m`` as
   weights, for each scale ``s`` in ``scales`` (images resized bilinearly with antialiasing, the mask by
   area averaging)::

       ssim_s = sum m_s (1 - SSIM(I_s, I'_s)) / sum m_s          (per-pixel SSIM map, mean over channels)
       grad_s = sum m_s |grad I_s - grad I'_s|_1 / sum m_s      (Sobel, kornia.filters.spatial_gradient,
                                                                 normalised; mean over channels and x/y)
       L_frame = sum_s (ssim_s + lambda_grad * grad_s)

   SSIM is kornia's (Gaussian window, sigma 1.5, ``window_size`` 11 or the largest odd size that fits the
   scale); ``L = mean_{b, t} L_frame``. Frames with no valid pixel contribute 0.

With ``v`` equal to the real orientation, a global shutter and ``K_out`` equal to the (undistorted,
centred) camera matrix both warps are the identity at pixel centres and the loss is ~0; otherwise two
bilinear resamplings at sub-pixel offsets blur the content and the loss grows.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from kornia.filters import spatial_gradient
from kornia.metrics import ssim

from fwstab.geometry.camera import CameraModel
from fwstab.losses._sampling import pixel_grid, sample_pixels
from fwstab.warp.core import output_K, output_to_source, source_to_output

Tensor = torch.Tensor


def _setup(frames: Tensor, camera: CameraModel, K_out: Tensor | None, like: Tensor):
    h, w = frames.shape[-2:]
    cam = camera if (camera.width, camera.height) == (w, h) else camera.scaled(w, h)
    K = torch.as_tensor(output_K(cam, 1.0) if K_out is None else K_out).to(dtype=like.dtype, device=like.device)
    K0 = K.reshape(-1, 3, 3)[0]
    W_o, H_o = round(2 * float(K0[0, 2]) + 1), round(2 * float(K0[1, 2]) + 1)
    return cam, K, H_o, W_o


def warp_to_output(
    frames: Tensor, v: Tensor, q_rows: Tensor, camera: CameraModel, K_out: Tensor | None = None
) -> tuple[Tensor, Tensor]:
    """Stabilized frames ``(B, T, 3, H_o, W_o)`` and their validity ``(B, T, H_o, W_o)`` bool (step 1)."""
    cam, K, H_o, W_o = _setup(frames, camera, K_out, v)
    *lead, C, h, w = frames.shape
    p = pixel_grid(H_o, W_o, v.dtype, v.device).reshape(-1, 2).expand(*lead, H_o * W_o, 2)
    src = output_to_source(p, K, v, q_rows, cam).reshape(-1, H_o, W_o, 2)
    img = frames.to(v.dtype).reshape(-1, C, h, w)
    out, valid = sample_pixels(img, src)
    return out.reshape(*lead, C, H_o, W_o), valid.reshape(*lead, H_o, W_o)


def warp_back(
    frames: Tensor, v: Tensor, q_rows: Tensor, camera: CameraModel, K_out: Tensor | None = None
) -> tuple[Tensor, Tensor]:
    """The stabilized frames warped back onto the raw pixels ``(B, T, 3, h, w)`` and the validity of both
    warps ``(B, T, h, w)`` bool (steps 1-2)."""
    cam, K, _, _ = _setup(frames, camera, K_out, v)
    *lead, C, h, w = frames.shape
    stab, valid_s = warp_to_output(frames, v, q_rows, camera, K_out)
    x = pixel_grid(h, w, v.dtype, v.device).reshape(-1, 2).expand(*lead, h * w, 2)
    o = source_to_output(x, cam, q_rows, v, K).reshape(-1, h, w, 2)
    H_o, W_o = stab.shape[-2:]
    back, valid_o = sample_pixels(stab.reshape(-1, C, H_o, W_o), o)
    vs, _ = sample_pixels(valid_s.reshape(-1, 1, H_o, W_o).to(v.dtype), o)
    valid = valid_o & (vs[:, 0] > 0.999)
    return back.reshape(*lead, C, h, w), valid.reshape(*lead, h, w)


def _resize(x: Tensor, size: tuple[int, int], mode: str) -> Tensor:
    if tuple(x.shape[-2:]) == size:
        return x
    if mode == "area":
        return F.interpolate(x, size=size, mode="area")
    return F.interpolate(x, size=size, mode="bilinear", align_corners=False, antialias=True)


def _window(window_size: int, h: int, w: int) -> int:
    ws = min(window_size, h, w)
    return max(1, ws if ws % 2 == 1 else ws - 1)


def reconstruction_terms(
    frames: Tensor,
    v: Tensor,
    q_rows: Tensor,
    camera: CameraModel,
    K_out: Tensor | None = None,
    scales: tuple[float, ...] = (1.0, 0.5, 0.25),
    window_size: int = 11,
) -> dict[str, Tensor]:
    """``{"ssim", "grad", "valid_fraction"}`` scalars: the SSIM and gradient terms summed over scales and
    averaged over frames (module docstring, step 3), and the mean fraction of valid raw pixels."""
    C, h, w = frames.shape[-3:]
    img = frames.to(v.dtype).reshape(-1, C, h, w)
    back, valid = warp_back(frames, v, q_rows, camera, K_out)
    m = valid.reshape(-1, 1, h, w).to(v.dtype)
    back = m * back.reshape(-1, C, h, w) + (1.0 - m) * img
    ssim_t = img.new_zeros(img.shape[0])
    grad_t = img.new_zeros(img.shape[0])
    for s in scales:
        size = (max(1, round(h * s)), max(1, round(w * s)))
        a, b, ms = _resize(img, size, "bilinear"), _resize(back, size, "bilinear"), _resize(m, size, "area")
        den = ms.sum((-3, -2, -1)).clamp_min(1e-12)
        smap = ssim(a, b, _window(window_size, *size))
        ssim_t = ssim_t + (ms * (1.0 - smap)).mean(-3, keepdim=True).sum((-3, -2, -1)) / den
        g = (spatial_gradient(a) - spatial_gradient(b)).abs().mean((-4, -3))  # (N, h_s, w_s)
        grad_t = grad_t + (ms[:, 0] * g).sum((-2, -1)) / den
    return {
        "ssim": ssim_t.mean(),
        "grad": grad_t.mean(),
        "valid_fraction": m.mean(),
    }


def reconstruction_loss(
    frames: Tensor,
    v: Tensor,
    q_rows: Tensor,
    camera: CameraModel,
    K_out: Tensor | None = None,
    scales: tuple[float, ...] = (1.0, 0.5, 0.25),
    lambda_grad: float = 1.0,
    window_size: int = 11,
) -> Tensor:
    """``sum_s (1 - SSIM) + lambda_grad * L1(gradients)`` between raw and warped-back frames on valid pixels
    (scalar, mean over batch and frames; module docstring)."""
    t = reconstruction_terms(frames, v, q_rows, camera, K_out, scales, window_size)
    return t["ssim"] + lambda_grad * t["grad"]

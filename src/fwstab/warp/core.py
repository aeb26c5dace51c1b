"""The stabilizing warp's geometry (SPEC 5.8), and its differentiable ``grid_sample`` warp.

Conventions: orientations are camera-to-world unit quaternions ``(w, x, y, z)``; the *real* camera of a
frame is given per row, ``q_rows (..., R, 4)`` for ``R`` rows spread evenly from the top (row 0) to the
bottom (row ``H - 1``) of the source image (``R = 1``: global shutter); the *virtual* (stabilized) camera is
one orientation per frame ``q_virtual (..., 4)``. The output image is a pinhole view with matrix ``K_out``
(``(..., 3, 3)``; see :func:`output_K`); the source image is seen through the clip's lens model. Pixels as
OpenCV: the centre of the top-left pixel is ``(0, 0)``.

- :func:`output_to_source`: output pixel ``p`` -> ray ``K_out^-1 p`` -> world by the virtual orientation ->
  the real camera at the row where that ray lands, found by fixed-point iteration from the middle row ->
  source pixel through the lens. The one implementation of that map: the coarse warp grids
  (:mod:`fwstab.warp.grid`), the zoom's crop test, the losses and :func:`warp_torch` all call it.
- :func:`source_to_output`: the inverse, closed form (a source pixel knows its own row).
- :func:`warp_torch`: images warped by ``grid_sample`` at :func:`output_to_source`'s points (training).

Rows between the given ones are interpolated linearly in quaternion space and renormalised (rows are
tens of microseconds apart; the error is far below 1e-6 rad). All functions broadcast over leading dims, and
(but :func:`warp_torch`) take numpy arrays (the stabilize path: no torch in the process) or torch tensors
(training, differentiable) and return the same kind (:mod:`fwstab.geometry.xp`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from fwstab.geometry import xp
from fwstab.geometry.camera import CameraModel, FisheyeCamera, PinholeCamera
from fwstab.geometry.quaternion import broadcast_shapes, quat_normalize, quat_to_matrix

if TYPE_CHECKING:
    pass

Tensor = Any  # a numpy array or a torch tensor


def output_K(
    camera: CameraModel,
    zoom: float | Tensor = 1.0,
    width: int | None = None,
    height: int | None = None,
    dtype: Any = None,
) -> Tensor:
    """Pinhole ``K_out`` for an output of ``width x height`` (default: the source size) whose focal length is
    the source's (``fx``, ``fy`` scaled to the output size) times ``zoom`` (> 1 crops in), centred. A tensor
    when ``zoom`` is one or ``dtype`` is a torch dtype, else a numpy array; float64 unless ``dtype`` says."""
    w = camera.width if width is None else int(width)
    h = camera.height if height is None else int(height)
    if xp.is_torch(zoom) or xp.is_torch_dtype(dtype):
        import torch

        ns, dtype = torch, torch.float64 if dtype is None else dtype
        zoom = torch.as_tensor(zoom, dtype=dtype)
    else:
        ns, dtype = np, np.float64 if dtype is None else dtype
        zoom = np.asarray(zoom, dtype=dtype)
    fx = camera.fx * w / camera.width * zoom
    fy = camera.fy * h / camera.height * zoom
    K = ns.zeros((*zoom.shape, 3, 3), dtype=dtype)
    K[..., 0, 0] = fx
    K[..., 1, 1] = fy
    K[..., 0, 2] = (w - 1) / 2.0
    K[..., 1, 2] = (h - 1) / 2.0
    K[..., 2, 2] = 1.0
    return K


def interp_rows(q_rows: Tensor, y: Tensor, height: int) -> Tensor:
    """Orientations ``(..., N, 4)`` at source rows ``y`` (``(..., N)``, px) from ``q_rows (..., R, 4)``."""
    R = q_rows.shape[-2]
    if R == 1:
        return xp.expand(q_rows, *y.shape, 4)
    pos = xp.clip(y * ((R - 1) / max(height - 1, 1)), 0, R - 1)
    batch = broadcast_shapes(q_rows.shape[:-2], y.shape[:-1])
    if xp.is_torch(q_rows, y):
        import torch

        i0 = pos.detach().floor().long().clamp(max=R - 2)
        a = (pos - i0.to(pos.dtype)).unsqueeze(-1)
        idx = i0.unsqueeze(-1).expand(*i0.shape, 4)
        qr = q_rows.expand(*batch, R, 4)
        idx = idx.expand(*batch, *idx.shape[-2:])
        q0 = torch.gather(qr, -2, idx)
        q1 = torch.gather(qr, -2, idx + 1)
        q1 = torch.where((q0 * q1).sum(-1, keepdim=True) < 0, -q1, q1)
    else:
        i0 = np.minimum(np.floor(pos).astype(np.int64), R - 2)
        a = (pos - i0.astype(pos.dtype))[..., None]
        qr = np.broadcast_to(q_rows, (*batch, R, 4))
        idx = np.broadcast_to(i0[..., None], (*batch, i0.shape[-1], 1))
        q0 = np.take_along_axis(qr, idx, axis=-2)
        q1 = np.take_along_axis(qr, idx + 1, axis=-2)
        q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
    return quat_normalize(q0 * (1 - a) + q1 * a)


def _apply(R: Tensor, v: Tensor) -> Tensor:
    return (R @ v[..., None])[..., 0]


def _times(v: Tensor, M: Tensor) -> Tensor:
    """Row vectors ``v (B, N, 3)`` times matrices ``M (B, 3, 3)``: a batched product on tensors; on arrays
    element by element (each entry the sum of its three products in order), so no BLAS call (whose threads
    spin on a machine whose cores the decoder and encoder already keep busy)."""
    if xp.is_torch(v, M):
        return v @ M
    return np.stack(
        [v[..., 0] * M[:, None, 0, i] + v[..., 1] * M[:, None, 1, i] + v[..., 2] * M[:, None, 2, i] for i in range(3)],
        -1,
    )


class OutputLens:
    """The output's projection for a lens-correction amount ``correction`` in ``[0, 1)`` (Gyroflow's slider;
    1 = the rectilinear output of :func:`output_K`, which needs no object: ``None`` everywhere).

    A ray at angle ``θ`` from the optical axis lands at normalised output radius
    ``ρ(θ) = c tan θ + (1 - c) D(θ)``, ``D`` the source lens's radial mapping (fisheye: ``θ_d(θ)``; pinhole:
    ``r (1 + k1 r² + k2 r⁴ + k3 r⁶)``, ``r = tan θ``, tangential terms left out), in the direction of the
    output pixel from the centre; normalised by ``K_out`` as the rectilinear output is (``x = (u - cx) / fx``).
    So ``c = 0`` keeps the input's own projection (a still camera at zoom 1 is the identity warp, up to the
    principal point's shift to the centre) and only rotation and rolling shutter are corrected; in between,
    a blend of the two radii. ``ρ`` is increasing in ``θ`` (on ``[0, θ_max)``, the lens's valid angle, below
    90° when ``c > 0``); the inverse is found by Newton's method from ``atan ρ``."""

    def __init__(self, camera: CameraModel, correction: float) -> None:
        c = float(correction)
        if not 0.0 <= c < 1.0:
            raise ValueError(f"OutputLens correction must be in [0, 1), got {correction}")
        if not isinstance(camera, (FisheyeCamera, PinholeCamera)):
            raise ValueError(f"no radial model for {type(camera).__name__}")
        self.camera, self.correction = camera, c
        limit = camera.theta_max if isinstance(camera, FisheyeCamera) else math.pi / 2
        self.theta_lim = min(limit, math.pi / 2) - 1e-6 if c > 0 else limit - 1e-6

    def _radius(self, th: Tensor) -> tuple[Tensor, Tensor]:
        """``(ρ(θ), dρ/dθ)``."""
        cam, c = self.camera, self.correction
        t = xp.namespace(th).tan(th)
        sec2 = 1.0 + t * t
        if isinstance(cam, FisheyeCamera):
            d, dd = cam._theta_d(th), cam._dtheta_d(th)
        else:
            k1, k2, _, _, k3 = cam.dist
            r2 = t * t
            d = t * (1 + r2 * (k1 + r2 * (k2 + r2 * k3)))
            dd = (1 + r2 * (3 * k1 + r2 * (5 * k2 + r2 * 7 * k3))) * sec2
        return c * t + (1 - c) * d, c * sec2 + (1 - c) * dd

    def rays(self, x: Tensor, y: Tensor) -> Tensor:
        """Unit rays ``(..., 3)`` through normalised output coordinates ``x, y``."""
        ns = xp.namespace(x)
        rho = ns.sqrt(x * x + y * y)
        th = xp.clip(ns.atan(rho), hi=self.theta_lim)
        for _ in range(12):
            r, dr = self._radius(th)
            th = xp.clip(th - (r - rho) / xp.clip(dr, lo=1e-9), 0.0, self.theta_lim)
        s = ns.where(rho > 1e-12, ns.sin(th) / xp.clip(rho, lo=1e-12), ns.ones_like(rho))
        return xp.stack([x * s, y * s, ns.cos(th)], axis=-1)

    def __repr__(self) -> str:
        return f"OutputLens({self.camera.kind}, correction={self.correction})"


def output_lens(camera: CameraModel, correction: float) -> OutputLens | None:
    """``None`` (rectilinear) for ``correction = 1``, else :class:`OutputLens`; outside ``[0, 1]``: an error."""
    c = float(correction)
    if not 0.0 <= c <= 1.0:
        raise ValueError(f"lens_correction must be in [0, 1], got {correction}")
    return None if c == 1.0 else OutputLens(camera, c)


def _rays(x: Tensor, y: Tensor, lens: OutputLens | None) -> Tensor:
    """Rays through normalised output coordinates: rectilinear ``(x, y, 1)`` (not unit) or ``lens``'s."""
    return xp.stack([x, y, xp.namespace(x).ones_like(x)], axis=-1) if lens is None else lens.rays(x, y)


def output_rays(p_out: Tensor, K_out: Tensor, lens: OutputLens | None = None) -> Tensor:
    """Unit rays (output camera frame) through output pixels ``(..., N, 2)`` (``lens``: the output projection,
    None = rectilinear)."""
    fx, fy = K_out[..., 0, 0, None], K_out[..., 1, 1, None]
    cx, cy = K_out[..., 0, 2, None], K_out[..., 1, 2, None]
    x = (p_out[..., 0] - cx) / fx
    y = (p_out[..., 1] - cy) / fy
    ray = _rays(x, y, lens)
    return ray / xp.norm(ray, axis=-1, keepdims=True)


def _continuous(q: Tensor) -> Tensor:
    """Flip signs along the rows so neighbouring quaternions are in the same hemisphere."""
    if xp.is_torch(q):
        import torch

        sign = torch.cumprod(torch.where((q[..., 1:, :] * q[..., :-1, :]).sum(-1) < 0, -1.0, 1.0), dim=-1)
        return torch.cat([q[..., :1, :], q[..., 1:, :] * sign[..., None].to(q.dtype)], dim=-2)
    sign = np.cumprod(np.where(np.sum(q[..., 1:, :] * q[..., :-1, :], axis=-1) < 0, -1.0, 1.0), axis=-1)
    return np.concatenate([q[..., :1, :], q[..., 1:, :] * sign[..., None].astype(q.dtype)], axis=-2)


def _lerp(a: Tensor, b: Tensor, t: Tensor) -> Tensor:
    return a + t * (b - a)


def output_to_source(
    p_out: Tensor | np.ndarray,
    K_out: Tensor | np.ndarray,
    q_virtual: Tensor | np.ndarray,
    q_rows: Tensor | np.ndarray,
    camera: CameraModel,
    iterations: int = 3,
    *,
    rows0: Tensor | None = None,
    secant: bool = False,
    extrapolate_rows: bool = False,
    dtype: Any = None,
    lens: OutputLens | None = None,
) -> Tensor:
    """Source pixels ``(..., N, 2)`` sampled by output pixels ``p_out (..., N, 2)`` (differentiable on tensors).

    The landing row is found by fixed-point iteration ``y <- project(R(q_real(y))^T d).y`` from the middle
    row, ``iterations`` projections in all. The plain iteration contracts by the row sensitivity ``rho ~ f
    omega readout / H`` per step (~0.1 at the 10 rad/s of a flapping wing, where 3 steps leave ~0.4 px);
    ``secant``: secant steps on ``f(y) = project(y).y - y`` after the first (superlinear). ``rows0 (..., N)``:
    the first step's landing rows instead of the middle row. Beyond the first / last sensor row the row
    orientation is held (``extrapolate_rows=False``) or extrapolated linearly (True: what the coarse warp
    grids and the zoom use, so the map stays smooth across the source border; a kink there cost 0.16 px of
    interpolation error). Element-wise ops (no per-point 3x3 products): several times faster than matrix
    products on a coarse grid. A tensor when any input is one (computed in torch), else a numpy array.
    ``dtype``: the computation's (a torch or numpy dtype; default the inputs' promoted, float64 for integer
    inputs). ``lens``: the output projection (:class:`OutputLens`; None = rectilinear, ``K_out^-1 p``).
    """
    if xp.is_torch(p_out, K_out, q_virtual, q_rows, rows0) or xp.is_torch_dtype(dtype):
        import torch

        ts = [torch.as_tensor(a) for a in (p_out, K_out, q_virtual, q_rows)]
        if dtype is None:
            dtype = ts[0].dtype
            for t in ts[1:]:
                dtype = torch.promote_types(dtype, t.dtype)
            dtype = dtype if dtype.is_floating_point else torch.float64
        dev = ts[3].device
        p, K, qv, qr = (t.to(dtype=dtype, device=dev) for t in ts)
    else:
        arrs = [np.asarray(a) for a in (p_out, K_out, q_virtual, q_rows)]
        if dtype is None:
            dtype = np.result_type(*arrs)
            dtype = dtype if np.issubdtype(dtype, np.floating) else np.dtype(np.float64)
        p, K, qv, qr = (a.astype(dtype, copy=False) for a in arrs)
    ns = xp.namespace(p)
    N, R = p.shape[-2], qr.shape[-2]
    batch = broadcast_shapes(p.shape[:-2], K.shape[:-2], qv.shape[:-1], qr.shape[:-2])
    B = math.prod(batch)
    p = p.reshape(1, N, 2) if math.prod(p.shape[:-2]) == 1 else xp.expand(p, *batch, N, 2).reshape(B, N, 2)
    K = xp.expand(K, *batch, 3, 3).reshape(B, 3, 3)
    qv = xp.expand(qv, *batch, 4).reshape(B, 4)
    qr = _continuous(xp.expand(qr, *batch, R, 4).reshape(B, R, 4))
    fx, fy, cx, cy = K[:, 0, 0, None], K[:, 1, 1, None], K[:, 0, 2, None], K[:, 1, 2, None]
    x = (p[..., 0] - cx) / fx
    y = (p[..., 1] - cy) / fy
    rays = _rays(x, y, lens)  # (B, N, 3); norm irrelevant for a projection
    d = _times(rays, xp.swap_last(quat_to_matrix(qv)))  # world directions, v_world = R(q_v) v
    H = camera.height
    if R == 1:
        return camera.project(_times(d, quat_to_matrix(qr[:, 0]))).reshape(*batch, N, 2)
    if ns is np:
        comps = [np.ascontiguousarray(qr[..., k].reshape(-1)) for k in range(4)]
        base = (np.arange(B) * R)[:, None]
    else:
        comps = [qr[..., k].reshape(-1).contiguous() for k in range(4)]
        base = (ns.arange(B, device=p.device) * R)[:, None]
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    scale = (R - 1) / max(H - 1, 1)

    def project_at(yrow: Tensor | None) -> Tensor:
        """Project each world ray with the real camera at row ``yrow`` (None: the middle row)."""
        if yrow is None:  # one rotation per frame
            pos = (H - 1) / 2.0 * scale
            i0 = min(int(math.floor(pos)), R - 2)
            q = _lerp(qr[:, i0], qr[:, i0 + 1], pos - i0)
            return camera.project(_times(d, quat_to_matrix(q / xp.norm(q, axis=-1, keepdims=True))))
        pos = yrow * scale if extrapolate_rows else xp.clip(yrow * scale, 0, R - 1)
        i0t = xp.clip(ns.floor(pos), 0, R - 2)
        at = pos - i0t
        idx = xp.to_int(i0t) + base
        w, qx, qy, qz = (_lerp(ns.take(c, idx), ns.take(c, idx + 1), at) for c in comps)
        inv = xp.rsqrt(w * w + qx * qx + qy * qy + qz * qz)
        w, qx, qy, qz = w * inv, qx * inv, qy * inv, qz * inv
        # R(q)^T d = rotate by conj(q): t = 2 (u x d) with u = -(x, y, z); v = d + w t + u x t
        tx = -2.0 * (qy * dz - qz * dy)
        ty = -2.0 * (qz * dx - qx * dz)
        tz = -2.0 * (qx * dy - qy * dx)
        vx = dx + w * tx - (qy * tz - qz * ty)
        vy = dy + w * ty - (qz * tx - qx * tz)
        vz = dz + w * tz - (qx * ty - qy * tx)
        return camera.project(xp.stack([vx, vy, vz], axis=-1))

    yr = None
    if rows0 is not None:
        if ns is np:
            r0 = np.asarray(rows0, dtype=dtype)
        else:
            r0 = ns.as_tensor(rows0).to(dtype=dtype, device=p.device)
        yr = r0.reshape(B, N) if math.prod(r0.shape) == B * N else xp.expand(r0, *batch, N).reshape(B, N)
    y_prev = f_prev = None
    n_iter = max(1, int(iterations))
    for k in range(n_iter):
        src = project_at(yr)
        if k == n_iter - 1:
            break
        g = src[..., 1]
        if not secant or yr is None:
            y_new = g
        else:  # secant step on f(y) = g(y) - y (superlinear; g is nearly linear in y)
            f = g - yr
            if f_prev is None:
                y_new = g
            else:
                den = f - f_prev
                ok = ns.abs(den) > 1e-9
                with np.errstate(divide="ignore", invalid="ignore"):
                    y_new = ns.where(ok, yr - f * (yr - y_prev) / ns.where(ok, den, ns.ones_like(den)), g)
            y_prev, f_prev = yr, f
        yr = y_new
    return src.reshape(*batch, N, 2)


def source_to_output(p_src: Tensor, camera: CameraModel, q_rows: Tensor, q_virtual: Tensor, K_out: Tensor) -> Tensor:
    """Output pixels ``(..., N, 2)`` where source pixels ``p_src (..., N, 2)`` land (closed form)."""
    Rr = quat_to_matrix(interp_rows(q_rows, p_src[..., 1], camera.height))
    d = _apply(Rr, camera.unproject(p_src))
    v = _apply(xp.swap_last(quat_to_matrix(q_virtual))[..., None, :, :], d)
    x = K_out[..., 0, 0, None] * v[..., 0] / v[..., 2] + K_out[..., 0, 2, None]
    y = K_out[..., 1, 1, None] * v[..., 1] / v[..., 2] + K_out[..., 1, 2, None]
    return xp.stack([x, y], axis=-1)


def warp_torch(
    images: Tensor,
    K_out: Tensor,
    q_virtual: Tensor,
    q_rows: Tensor,
    camera: CameraModel,
    out_h: int,
    out_w: int,
    iterations: int = 6,
    return_mask: bool = False,
) -> Tensor | tuple[Tensor, Tensor]:
    """Differentiable warp ``(B, C, H, W)`` float -> ``(B, C, out_h, out_w)`` by ``grid_sample``.

    ``K_out (B, 3, 3)`` or ``(3, 3)``, ``q_virtual (B, 4)``, ``q_rows (B, R, 4)``; ``camera`` is the source
    lens at any resolution: when the images are another size, source pixels are scaled pixel-centre-aware
    (``u' = (u + 0.5) W / camera.width - 0.5``). Bilinear, zeros outside, ``align_corners=False`` with pixel
    ``u`` at ``(2 u + 1) / W - 1``: the ``cv2.remap`` pixel-centre convention, zeros outside as its
    ``BORDER_CONSTANT``. Gradients flow to the orientations (and ``K_out``). ``return_mask``: also the ``(B,
    1, out_h, out_w)`` mask of output pixels whose source lies inside the image. ``iterations`` (of the
    landing-row fixed point) defaults to 6, not :func:`output_to_source`'s 3: 3 plain steps leave up to
    ~0.4 px at a flapping wing's rotation rates, 6 leave < 0.001 px.
    """
    import torch

    B, _, H, W = images.shape
    dt = torch.float64
    ys, xs = torch.meshgrid(
        torch.arange(out_h, dtype=dt, device=images.device),
        torch.arange(out_w, dtype=dt, device=images.device),
        indexing="ij",
    )
    p = torch.stack([xs, ys], dim=-1).reshape(1, -1, 2)
    K = torch.as_tensor(K_out).to(dt)
    K = K.expand(B, 3, 3) if K.dim() == 2 else K
    src = output_to_source(p, K, q_virtual.to(dt), q_rows.to(dt), camera, iterations)  # (B, N, 2)
    u = (src[..., 0] + 0.5) * (W / camera.width) - 0.5
    v = (src[..., 1] + 0.5) * (H / camera.height) - 0.5
    grid = torch.stack([(2 * u + 1) / W - 1, (2 * v + 1) / H - 1], dim=-1).reshape(B, out_h, out_w, 2)
    out = torch.nn.functional.grid_sample(
        images, grid.to(images.dtype), mode="bilinear", padding_mode="zeros", align_corners=False
    )
    if not return_mask:
        return out
    inside = (u >= -0.5) & (u <= W - 0.5) & (v >= -0.5) & (v <= H - 0.5)
    return out, inside.reshape(B, 1, out_h, out_w).to(images.dtype)

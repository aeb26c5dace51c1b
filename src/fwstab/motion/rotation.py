"""Camera rotation from optical flow alone (no IMU).

For a flow field from frame ``a`` to frame ``b`` and the camera model, every (background) pixel gives a ray
pair ``r_a = unproject(p)``, ``r_b = unproject(p + flow(p))``. For a pure rotation the world direction is
shared: ``R_a r_a = R_b r_b``, so ``r_b = R_rel^T r_a`` with ``R_rel = R_a^T R_b`` the body-frame rotation
from ``a`` to ``b`` (``q_b = q_a ⊗ q_rel``, the same quantity a gyro integrates between the two frames).
``R_rel`` is the orthogonal Procrustes (Kabsch) solution, made robust by iteratively re-weighted least
squares (Cauchy weights on the angular residual). Far-field scenes (a flying camera) make translation
negligible; near objects and moving objects are down-weighted or masked.

With a rolling shutter the rows of a frame are read at different times; the fitted rotation is that between
the rows the fit actually relied on: ``row_a`` / ``row_b`` are the weighted mean rows of the samples in the
two frames (the middle rows for a uniformly textured frame, lower when the sky at the top is blank), so the
rotation is between read-out times ``t_a + row_a / H * readout`` and ``t_b + row_b / H * readout``; that is
what :mod:`fwstab.motion.sync` compares against the gyro.

On noisy video (a dark sensor's: :func:`frame_noise` above :data:`MAX_SYNC_NOISE` gray levels) the whole-flight
sync's flow (:func:`ranged_band_rotations`) rests on the gray frames smoothed by a Gaussian of
:data:`SYNC_SIGMA` px at the working size (:func:`sync_frame`): on dark validation clips its offsets came 0.199
-> 0.166 ms RMS from the truth. So is blocky video (heavy compression: its deblocking changes the frames by more
than :data:`MAX_SYNC_GAP` gray levels, :func:`~fwstab.io.video.decode_gap`): on CRF 40 validation clips it
brings two of five into the basin. Other video is taken as it is: the same smoothing gained 0.02-0.04 ms on
clean synthetic clips but moved a real phone clip's offset by 1.1 ms (docs/research/sync-degraded-video.md).
"""

from __future__ import annotations

import functools
import itertools
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel

if TYPE_CHECKING:
    from fwstab.data.clip import Clip
from fwstab.geometry.quaternion import matrix_to_quat, quat_log

#: σ (px at the working size) of the Gaussian a noisy or blocky video's frames are smoothed with before the
#: whole-flight sync's flow (module docstring)
SYNC_SIGMA = 2.0
#: a video is noisy for the sync above this many gray levels of :func:`frame_noise` (the median over its first
#: NOISE_FRAMES frames at the working size): 1.45-1.49 on the dark validation clips; 0.01-0.21 on clean,
#: blurred, hazy or compressed 640x360 ones, 0.42 on 1080p, 0.17 and 0.24 on two real clips
MAX_SYNC_NOISE, NOISE_FRAMES = 1.0, 6
#: and blocky for it (heavy compression) above MAX_SYNC_GAP gray levels of :func:`~fwstab.io.video.decode_gap`
#: (deblocked against not, the first NOISE_FRAMES frames at the working size): 1.6-3.2 under CRF 40, 0.3-0.9 on
#: clean, blurred, dark or hazy 640x360 video, 0.36 on 1080p, 0.26 and 0.15 on two real clips
MAX_SYNC_GAP, SMOOTH_BLOCKY = 1.0, True
_NOISE_KERNEL = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)


def frame_noise(gray: np.ndarray, block: int = 8, flat: float = 10.0) -> float:
    """The sensor noise of a gray frame (gray levels): Immerkær's estimate (the mean absolute response to a
    Laplacian difference kernel, times ``sqrt(π / 2) / 6``) over ``block`` x ``block`` tiles, its ``flat``-th
    percentile over the tiles (the flattest, where texture adds little): about 0.8 of a white noise's σ; 0 for a
    frame without one whole tile inside its 1 px border."""
    r = np.abs(cv2.filter2D(gray.astype(np.float32), -1, _NOISE_KERNEL)[1:-1, 1:-1]) * (math.sqrt(math.pi / 2) / 6)
    h, w = (r.shape[0] // block) * block, (r.shape[1] // block) * block
    if h == 0 or w == 0:
        return 0.0
    tiles = r[:h, :w].reshape(h // block, block, w // block, block).mean(axis=(1, 3))
    return float(np.percentile(tiles, flat))


@functools.lru_cache(maxsize=16)
def _sync_sigma(video: str, mtime_ns: int, size: tuple[int, int]) -> float:
    from fwstab.io.video import decode_gap, iter_luma

    noise = float(np.median([frame_noise(g) for g in iter_luma(video, size, NOISE_FRAMES)] or [0.0]))
    if noise > MAX_SYNC_NOISE or (SMOOTH_BLOCKY and decode_gap(video, size, True, NOISE_FRAMES) > MAX_SYNC_GAP):
        return SYNC_SIGMA
    return 0.0


def sync_sigma(video: Any, size: tuple[int, int]) -> float:
    """The σ the whole-flight sync smooths ``video``'s gray frames at ``size = (w, h)`` with: :data:`SYNC_SIGMA`
    on a noisy video (:func:`frame_noise` above :data:`MAX_SYNC_NOISE`) or a blocky one (its deblocking changes
    the frames by more than :data:`MAX_SYNC_GAP`), else 0."""
    try:
        mtime = os.stat(video).st_mtime_ns
    except OSError:
        raise InputError(video, "video file not found") from None
    return _sync_sigma(str(video), mtime, (int(size[0]), int(size[1])))


def sync_frame(gray: np.ndarray, sigma: float) -> np.ndarray:
    """A gray frame as the sync's flow sees it: smoothed by a Gaussian of ``sigma`` px (0: as it is)."""
    return cv2.GaussianBlur(gray, (0, 0), float(sigma)) if sigma > 0 else gray


@dataclass(frozen=True)
class FlowRotation:
    rotvec: np.ndarray  # (3,) rad, body frame, a -> b
    quat: np.ndarray  # (4,) q_rel
    inliers: float  # fraction of samples with residual below 3 x the robust scale
    residual_deg: float  # median angular residual of the samples
    n: int  # samples used
    row_a: float  # weighted mean row (pixels) of the samples in frame a: their mean read-out time
    row_b: float  # ... and of where they land in frame b
    band_rotvec: np.ndarray | None = None  # (bands, 3) rad: the rotation of each band of rows (NaN: too few points)
    band_rows: np.ndarray | None = None  # (bands, 2): their weighted mean rows in a and b, fractions of the height


def kabsch(ra: np.ndarray, rb: np.ndarray, w: np.ndarray) -> np.ndarray:
    """R minimising sum w |rb - R^T ra|^2, i.e. R = argmin sum w |R rb - ra|^2 (rays ``(N, 3)``, ``w (N,)``)."""
    U, _, Vt = np.linalg.svd((ra * w[:, None]).T @ rb)  # sum w ra rb^T
    D = np.eye(3)
    D[2, 2] = np.sign(np.linalg.det(U @ Vt))
    return U @ D @ Vt


def robust_rotation(ra: np.ndarray, rb: np.ndarray, iterations: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """``(R, w)``: :func:`kabsch` re-weighted ``iterations`` times by Cauchy weights on the residual
    ``|rb - R^T ra|`` (scale 2 x 1.4826 x its median), and the last weights."""
    w = np.ones(len(ra))
    R = kabsch(ra, rb, w)
    for _ in range(iterations):
        res = np.linalg.norm(rb - ra @ R, axis=-1)  # R^T ra as row vectors: ra @ R
        scale = max(1.4826 * float(np.median(res)), 1e-5)
        w = 1.0 / (1.0 + (res / (2.0 * scale)) ** 2)
        R = kabsch(ra, rb, w)
    return R, w


@functools.lru_cache(maxsize=8)
def _grid_rays(camera: CameraModel, step: int, border: int) -> np.ndarray:
    """Rays ``(N, 3)`` of the sample grid (the same for every frame pair of a camera; read-only)."""
    H, W = camera.height, camera.width
    ys, xs = np.mgrid[border : H - border : step, border : W - border : step]
    rays = camera.unproject(np.stack([xs.reshape(-1), ys.reshape(-1)], -1).astype(np.float64))
    rays.flags.writeable = False
    return rays


def rotation_from_flow(
    camera: CameraModel,
    flow: np.ndarray,
    mask: np.ndarray | None = None,
    step: int = 4,
    iterations: int = 4,
    border: int = 2,
    bands: int = 0,
) -> FlowRotation:
    """Fit the rotation explaining ``flow`` (``(2, H, W)`` at ``camera``'s resolution).

    ``mask`` (``(H, W)`` bool) marks pixels to ignore (foreground). Samples every ``step`` pixels, skipping
    ``border`` pixels at the edges and flow that leaves the frame. ``bands > 0``: also the rotation of each of
    that many horizontal bands of rows (by the rows in frame ``a``): one Kabsch fit of the band's samples with
    the whole fit's robust weights (``band_rotvec``, ``band_rows``), a rolling shutter's rows read at
    different times (:func:`band_matrices`).
    """
    _, H, W = flow.shape
    if (camera.width, camera.height) != (W, H):
        raise ValueError(f"flow is {W}x{H} but the camera is {camera.width}x{camera.height}")
    ys, xs = np.mgrid[border : H - border : step, border : W - border : step]
    u = flow[0, ys, xs]
    v = flow[1, ys, xs]
    xb, yb = xs + u, ys + v
    ok = np.isfinite(u) & np.isfinite(v) & (xb >= 0) & (xb <= W - 1) & (yb >= 0) & (yb <= H - 1)
    if mask is not None:
        ok &= ~mask[ys, xs]
    if ok.sum() < 8:
        nan = np.full(3, np.nan)
        mid = (H - 1) / 2.0
        none = (np.full((bands, 3), np.nan), np.full((bands, 2), np.nan)) if bands > 0 else (None, None)
        return FlowRotation(nan, np.full(4, np.nan), 0.0, float("nan"), int(ok.sum()), mid, mid, *none)
    ya, yb_ok = ys[ok].astype(np.float64), yb[ok].astype(np.float64)
    ra = _grid_rays(camera, step, border)[ok.reshape(-1)]
    rb = camera.unproject(np.stack([xb[ok], yb_ok], -1).astype(np.float64))
    R, w = robust_rotation(ra, rb, iterations)
    res = np.linalg.norm(rb - ra @ R, axis=-1)
    scale = max(1.4826 * float(np.median(res)), 1e-5)
    if bands > 0:  # the whole fit's and the bands' matrices converted together (element-wise: the same values)
        mats, band_rows = band_matrices(ra, rb, w, ya, yb_ok, H, bands)
        qs = matrix_to_quat(np.concatenate([R[None], mats]))
        q, band = qs[0], (np.where(np.isnan(mats[:, :1, 0]), np.nan, quat_log(qs[1:])), band_rows)
    else:
        q, band = matrix_to_quat(R), (None, None)
    return FlowRotation(
        rotvec=quat_log(q),
        quat=q,
        inliers=float((res < 3 * scale).mean()),
        residual_deg=float(np.degrees(np.median(res))),
        n=int(ra.shape[0]),
        row_a=float((w * ya).sum() / w.sum()),
        row_b=float((w * yb_ok).sum() / w.sum()),
        band_rotvec=band[0],
        band_rows=band[1],
    )


def band_matrices(
    ra: np.ndarray, rb: np.ndarray, w: np.ndarray, ya: np.ndarray, yb: np.ndarray, height: int, bands: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per horizontal band of ``bands`` (by the rows ``ya`` in frame a, of ``height``): the :func:`kabsch`
    rotation matrix of its rays ``ra``/``rb`` under the weights ``w`` (a whole-frame robust fit's), ``(bands, 3,
    3)`` (NaN with fewer than 8 points), and its weighted mean rows in a and b, ``(bands, 2)`` fractions of the
    height."""
    edges = np.linspace(0, height, bands + 1)
    mats, rows = np.full((bands, 3, 3), np.nan), np.full((bands, 2), np.nan)
    for k in range(bands):
        m = (ya >= edges[k]) & (ya < edges[k + 1])
        wm = w[m]
        if len(wm) < 8 or not wm.sum() > 0:
            continue
        mats[k] = kabsch(ra[m], rb[m], wm)
        rows[k] = ((wm * ya[m]).sum() / wm.sum() / height, (wm * yb[m]).sum() / wm.sum() / height)
    return mats, rows


def clip_flow_rotations(
    clip: Clip,
    flow_backend: Any,
    cam: CameraModel,
    step: int = 4,
    progress: Callable[[int], None] | None = None,
    stop: int | None = None,
    pair_stride: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Forward flow rotations of every frame pair (``(N-1, 3)``) and the mean rows they rest on (``(N-1, 2)``,
    fractions of the height), streaming the clip once (what sync needs, without caching anything); ``stop``:
    only the first ``stop`` frames; ``pair_stride``: see :func:`flow_rotations`."""
    frames = clip.gray_frames((cam.width, cam.height), stop)
    return flow_rotations(frames, flow_backend, cam, step, progress, pair_stride)


def flow_rotations(
    frames: Any,
    flow_backend: Any,
    cam: CameraModel,
    step: int = 4,
    progress: Callable[[int], None] | None = None,
    pair_stride: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`clip_flow_rotations` of any stream of gray frames (resized to ``cam``'s size). ``pair_stride =
    s > 1``: only the pairs ``(i, i + 1)`` with ``i % s == 0`` are measured, the others are NaN (rotation and
    rows: what the sync and its checks already skip), so a long window costs ``1 / s`` of the flow."""
    rv, rows, _, _ = _measured(frames, flow_backend, cam, step, progress, pair_stride, 0, 0.0)
    return rv, rows


def flow_band_rotations(
    frames: Any,
    flow_backend: Any,
    cam: CameraModel,
    bands: int,
    step: int = 4,
    progress: Callable[[int], None] | None = None,
    pair_stride: int = 1,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`flow_rotations` with each pair's rotations in ``bands`` horizontal bands from the same flow and
    fit (:func:`rotation_from_flow` ``bands``): ``(rv (M, 3), rows (M, 2), band_rv (M, bands, 3), band_rows
    (M, bands, 2))``."""
    return _measured(frames, flow_backend, cam, step, progress, pair_stride, max(1, int(bands)), 0.0)


def _measured(
    frames: Any,
    flow_backend: Any,
    cam: CameraModel,
    step: int,
    progress: Callable[[int], None] | None,
    pair_stride: int,
    bands: int,
    sigma: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`flow_rotations`, and with ``bands > 0`` each measured pair's band rotations from the same
    flow (:func:`rotation_from_flow` ``bands``): ``(rv (M, 3), rows (M, 2), band_rv (M, bands, 3), band_rows
    (M, bands, 2))`` (NaN where unmeasured); the frames smoothed by ``sigma`` first (:func:`sync_frame`)."""
    s = max(1, int(pair_stride))
    rv, rows, brv, brows, prev = [], [], [], [], None
    nan = np.full(3, np.nan)
    skipped = (np.full((bands, 3), np.nan), np.full((bands, 2), np.nan))

    def unmeasured() -> None:
        rv.append(nan)
        rows.append((np.nan, np.nan))
        brv.append(skipped[0])
        brows.append(skipped[1])

    for i, img in enumerate(frames):
        if s > 1 and i % s > 1:  # neither starts nor ends a measured pair
            if i > 0:
                unmeasured()
            prev = None
            if progress is not None:
                progress(1)
            continue
        same = img.shape[:2] == (cam.height, cam.width)
        g = sync_frame(img if same else cv2.resize(img, (cam.width, cam.height), interpolation=cv2.INTER_AREA), sigma)
        if i > 0 and (prev is None or (i - 1) % s):
            unmeasured()
        elif prev is not None:
            r = rotation_from_flow(cam, flow_backend.compute(prev, g), step=step, bands=bands)
            rv.append(r.rotvec)
            rows.append((r.row_a / cam.height, r.row_b / cam.height))
            brv.append(skipped[0] if r.band_rotvec is None else r.band_rotvec)
            brows.append(skipped[1] if r.band_rows is None else r.band_rows)
        prev = g
        if progress is not None:
            progress(1)
    m = len(rv)
    return (
        np.asarray(rv).reshape(-1, 3),
        np.asarray(rows).reshape(-1, 2),
        np.asarray(brv).reshape(m, bands, 3),
        np.asarray(brows).reshape(m, bands, 2),
    )


def ranged_flow_rotations(
    video: Any,
    ranges: Sequence[tuple[int, int]],
    flow_backend: Any,
    cam: CameraModel,
    step: int = 4,
    progress: Callable[[int], None] | None = None,
    pair_stride: int = 1,
    index: Any = None,
    sigma: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`flow_rotations` of the frame ranges ``[start, stop)`` of ``video`` only (decoded by
    :func:`fwstab.io.video_ranges.iter_luma_ranges`: seeking, nothing decoded twice; overlapping or touching
    ranges are joined): ``(pair (M,), rotvec (M, 3), rows (M, 2))`` for every pair ``(i, i + 1)`` inside a
    range, ``pair`` its first frame ``i``; ``pair_stride`` counts from each joined range's start (NaN where
    not measured, as :func:`flow_rotations`). ``index``: the file's :func:`~fwstab.io.video_ranges.packet_index`;
    ``sigma``: the frames smoothed so first (:func:`sync_frame`; None: :func:`sync_sigma`'s)."""
    pair, rv, rows, _, _ = ranged_band_rotations(
        video, ranges, flow_backend, cam, 0, step, progress, pair_stride, index, sigma
    )
    return pair, rv, rows


def ranged_band_rotations(
    video: Any,
    ranges: Sequence[tuple[int, int]],
    flow_backend: Any,
    cam: CameraModel,
    bands: int,
    step: int = 4,
    progress: Callable[[int], None] | None = None,
    pair_stride: int = 1,
    index: Any = None,
    sigma: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`ranged_flow_rotations` and, from the same flow, each pair's rotations in ``bands`` horizontal
    bands (:func:`rotation_from_flow` ``bands``; 0: none): ``(pair (M,), rotvec (M, 3), rows (M, 2), band_rv
    (M, bands, 3), band_rows (M, bands, 2))``; ``sigma`` as :func:`ranged_flow_rotations`'."""
    from fwstab.io.video_ranges import iter_luma_ranges

    sigma = sync_sigma(video, (cam.width, cam.height)) if sigma is None else float(sigma)

    frames = iter_luma_ranges(video, ranges, (cam.width, cam.height), index=index)
    out: list[tuple[np.ndarray, ...]] = []
    for _, run in itertools.groupby(enumerate(frames), key=lambda x: x[1][0] - x[0]):  # runs of consecutive frames
        first: list[int] = []
        got = _measured(_first_noted(run, first), flow_backend, cam, step, progress, pair_stride, bands, sigma)
        out.append((first[0] + np.arange(len(got[0]), dtype=np.int64), *got))
    if not out:
        return (
            np.zeros(0, np.int64),
            np.zeros((0, 3)),
            np.zeros((0, 2)),
            np.zeros((0, bands, 3)),
            np.zeros((0, bands, 2)),
        )
    return tuple(np.concatenate(parts) for parts in zip(*out, strict=True))  # type: ignore[return-value]


def _first_noted(run: Any, first: list[int]) -> Any:
    """The gray frames of ``(k, (index, gray))`` items, noting the first index in ``first``."""
    for _, (i, g) in run:
        if not first:
            first.append(i)
        yield g

"""Rolling-shutter readout time estimated from optical flow and the gyro, with the time offset.

Gyroflow asks the user for the frame readout time. Here it is fitted from the same flow the sync uses. One
rotation per frame pair cannot tell it: a readout ``ρ`` moves the pair's mid-frame sampling time by about
``ρ/2``, which the time offset absorbs. Rows can: the rotation between two frames seen in a band of rows at
height fraction ``r`` spans ``[t_i + r ρ, t_{i+1} + r ρ]`` (SPEC 2: top-to-bottom readout), so the bands of
one pair sample the gyro at times ``ρ`` apart, and under jitter (wing beats, props) their rotations differ by
what the gyro turned in between. :func:`band_rotations` fits one rotation per band (``bands`` horizontal
strips) to each pair's flow; :func:`estimate_readout` searches offset and readout jointly (offsets within
one frame of the sync's, readouts from 0 to one frame interval), scoring the squared difference between each
band's flow rotation and the gyro integrated over that band's span (trimmed mean, as the sync).

Reported with the estimate: the interval of readouts whose cost stays within 5 % of the minimum (its
half-width is the uncertainty) and a confidence ``1 - min / median`` over the readout grid (0: the cost is
flat, the data cannot tell; near 1: a sharp minimum). Too little rotation, or a global-shutter camera, gives
a flat cost and a low confidence; the caller then keeps what it had.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel
from fwstab.geometry.quaternion import matrix_to_quat, quat_log
from fwstab.imu.data import ImuData
from fwstab.motion.rotation import _grid_rays, robust_rotation
from fwstab.motion.sync import _cumulative, _interp3, _trimmed_mean, estimate_offset


@dataclass(frozen=True)
class ReadoutResult:
    readout: float  # s
    offset: float  # s, refined with it (t_video = t_imu + offset)
    confidence: float
    interval: tuple[float, float]  # s: readouts within 5 % of the best cost
    n_pairs: int
    readouts: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    costs: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    @property
    def uncertainty(self) -> float:
        return 0.5 * (self.interval[1] - self.interval[0])


def band_rotations(
    camera: CameraModel, flow: np.ndarray, bands: int = 3, step: int = 4, iterations: int = 4, border: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """One rotation per horizontal band of ``flow`` (``(2, H, W)``): ``(bands, 3)`` rotation vectors (NaN for
    a band without enough points) and ``(bands, 2)`` the mean rows (fractions of the height) they rest on in
    the first and second frame. The same robust fit as :func:`fwstab.motion.rotation.rotation_from_flow`
    (Kabsch, Cauchy re-weighting), the rays unprojected once for all bands."""
    _, H, W = flow.shape
    ys, xs = np.mgrid[border : H - border : step, border : W - border : step]
    u, v = flow[0, ys, xs], flow[1, ys, xs]
    xb, yb = xs + u, ys + v
    ok = np.isfinite(u) & np.isfinite(v) & (xb >= 0) & (xb <= W - 1) & (yb >= 0) & (yb <= H - 1)
    ra_all = _grid_rays(camera, step, border)[ok.reshape(-1)]
    rb_all = camera.unproject(np.stack([xb[ok], yb[ok]], -1).astype(np.float64))
    ya, ybk = ys[ok].astype(np.float64), yb[ok].astype(np.float64)
    edges = np.linspace(0, H, bands + 1)
    rv = np.full((bands, 3), np.nan)
    rows = np.full((bands, 2), np.nan)
    for k in range(bands):
        m = (ya >= edges[k]) & (ya < edges[k + 1])
        if m.sum() < 8:
            continue
        R, w = robust_rotation(ra_all[m], rb_all[m], iterations)
        rv[k] = quat_log(matrix_to_quat(R))
        rows[k] = ((w * ya[m]).sum() / w.sum() / H, (w * ybk[m]).sum() / w.sum() / H)
    return rv, rows


def clip_band_rotations(
    frames: Iterable[np.ndarray],
    flow_backend: Any,
    camera: CameraModel,
    bands: int = 3,
    progress: Callable[[int], None] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`band_rotations` of every consecutive pair of ``frames`` (gray, any size: resized to
    ``camera``'s): ``(N-1, bands, 3)`` and ``(N-1, bands, 2)``."""
    rvs, rows, prev = [], [], None
    for img in frames:
        same = img.shape[:2] == (camera.height, camera.width)
        g = img if same else cv2.resize(img, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
        if prev is not None:
            rv, rw = band_rotations(camera, flow_backend.compute(prev, g), bands)
            rvs.append(rv)
            rows.append(rw)
        prev = g
        if progress is not None:
            progress(1)
    return np.asarray(rvs).reshape(-1, bands, 3), np.asarray(rows).reshape(-1, bands, 2)


def estimate_readout(
    imu: ImuData,
    t_start: np.ndarray,
    band_rv: np.ndarray,
    band_rows: np.ndarray,
    offset: float,
    max_readout: float | None = None,
    step: float = 2e-4,
    keep: float = 0.9,
) -> ReadoutResult:
    """Readout and offset fitted jointly (module docstring). ``imu``: camera axes; ``t_start``: the frames'
    start times (video clock, at least ``len(band_rv) + 1``); ``band_rv`` / ``band_rows`` from
    :func:`clip_band_rotations`; ``offset``: the sync's (searched within one frame interval of it)."""
    k = len(band_rv)
    t_start = np.asarray(t_start, dtype=np.float64)
    if k < 10 or len(t_start) < k + 1:
        raise InputError(None, f"readout estimation needs at least 10 frame pairs, got {k}")
    dt = float(np.median(np.diff(t_start[: k + 1])))
    ro_max = dt if max_readout is None else float(max_readout)
    readouts = np.arange(0.0, ro_max + 0.5 * step, step)
    offsets = offset + np.arange(-0.5 * dt, 0.5 * dt + 0.5 * step, step)
    ta, tb = t_start[:k, None], t_start[1 : k + 1, None]
    ok = np.isfinite(band_rv).all(-1) & np.isfinite(band_rows).all(-1)
    if ok.sum() < 10:
        raise InputError(None, "readout estimation: too few frame pairs with a rotation in every band")
    cum = _cumulative(imu)
    r = band_rv[ok]
    ra, rb = np.broadcast_to(band_rows[..., 0], ok.shape)[ok], np.broadcast_to(band_rows[..., 1], ok.shape)[ok]
    a0, b0 = np.broadcast_to(ta, ok.shape)[ok], np.broadcast_to(tb, ok.shape)[ok]
    costs = np.empty((len(readouts), len(offsets)))
    for i, ro in enumerate(readouts):
        sa, sb = a0 + ra * ro, b0 + rb * ro
        for j, tau in enumerate(offsets):
            g = _interp3(sb - tau, imu.t, cum) - _interp3(sa - tau, imu.t, cum)
            costs[i, j] = _trimmed_mean(((g - r) ** 2).sum(-1), keep)
    per_ro = costs.min(axis=1)
    i0 = int(np.argmin(per_ro))
    j0 = int(np.argmin(costs[i0]))
    best = float(per_ro[i0])
    within = readouts[per_ro <= best * 1.05]
    med = float(np.median(per_ro))
    conf = float(max(0.0, 1.0 - best / med)) if med > 0 else 0.0
    # sub-step refinement of the readout: a parabola through the minimum and its neighbours
    ro = float(readouts[i0])
    if 0 < i0 < len(readouts) - 1:
        c0, c1, c2 = per_ro[i0 - 1], per_ro[i0], per_ro[i0 + 1]
        den = c0 - 2 * c1 + c2
        if den > 0:
            ro += float(np.clip(0.5 * (c0 - c2) / den, -1.0, 1.0)) * step
    # the offset at that readout, refined continuously (the sync's golden-section search on every band's pair)
    tau = float(offsets[j0])
    try:
        fine = estimate_offset(
            imu, a0 + ra * ro, b0 + rb * ro, r, search=(tau - 2 * step, tau + 2 * step), coarse_step=step / 4
        )
        tau = fine.offset
    except InputError:
        pass
    return ReadoutResult(
        readout=ro,
        offset=tau,
        confidence=conf,
        interval=(float(within.min()), float(within.max())),
        n_pairs=int(ok.any(axis=1).sum()),
        readouts=readouts,
        costs=per_ro,
    )


def readout_summary(res: ReadoutResult) -> str:
    lo, hi = res.interval
    return (
        f"readout {res.readout * 1e3:.2f} ms (within 5 % of the best fit: {lo * 1e3:.2f}..{hi * 1e3:.2f} ms, "
        f"confidence {res.confidence:.2f}, {res.n_pairs} frame pairs), offset {res.offset * 1e3:+.2f} ms"
    )

"""Gyro–video synchronization: the constant IMU time offset, and the IMU orientation string.

Convention: ``t_video = t_imu + offset`` (the clip's ``meta.time_offset``).

Per consecutive frame pair ``k`` the flow gives the body rotation ``r_k`` between the two frames' middle
rows, read at ``s_a = t_a + mid * readout`` and ``s_b`` (see :mod:`fwstab.motion.rotation`). For a candidate
offset ``τ`` the gyro gives the rotation between IMU times ``s_a - τ`` and ``s_b - τ``. The offset minimises
a robust (trimmed) mean of ``|g_k(τ) - r_k|²``:

1. coarse search on a grid (default ±0.5 s, 2 ms steps) with the small-angle form ``g_k ≈ ∫ ω dt``
   (cumulative trapezoid integral of the gyro, interpolated: every candidate costs one ``np.interp``);
2. refinement by golden-section search on the exact relative rotations (integrated orientation, slerp)
   within ±2 grid steps of the coarse minimum, to ``tol`` (default 0.05 ms).

With ``gain=True`` each candidate's gyro rotations are first scaled per axis by the least-squares gain
``a_j = max(0, Σ_k g_kj r_kj / Σ_k g_kj²)`` (:func:`fitted_gain`): the cost is then blind to the flow's amplitude.
Without it a flow that sees only a fraction ``c`` of the rotation (weak texture, heavy compression: ``c`` 0.2-0.9)
pulls the minimum by ``∝ (1 - c)``: ``|g(τ)|²`` is not flat in ``τ`` over a finite set of pairs, and its slope
is weighed against the cross term ``2 c g(τ)·g(τ*)`` (on the synthetic clips a flow scaled by 0.5 moved the
offset by 0.1-0.5 ms).

``confidence`` is ``1 - cost(τ*) / median(cost over the grid)`` (1 = a sharp, unique minimum; near 0 = the
gyro does not explain the flow at any offset, e.g. a wrong orientation string or a static clip).
Candidate orientation strings are scored by the same minimum cost (:func:`estimate_orientation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul
from fwstab.imu.axes import all_orientations
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import OrientationTrack

#: an estimated offset below this confidence is reported and not used (``fwstab stabilize``'s sync)
MIN_SYNC_CONFIDENCE = 0.3


@dataclass(frozen=True)
class SyncResult:
    offset: float  # seconds, t_video = t_imu + offset
    confidence: float
    cost: float  # trimmed mean squared residual at the offset (rad^2)
    rms_residual_deg: float  # RMS residual rotation per frame pair at the offset (deg)
    n_pairs: int
    orientation: str = "XYZ"
    taus: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    costs: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)


def _trimmed_mean(e2: np.ndarray, keep: float, axis: int = -1) -> np.ndarray:
    k = max(1, int(math.ceil(keep * e2.shape[axis])))
    return np.sort(e2, axis=axis)[..., :k].mean(axis=axis)


def _cumulative(imu: ImuData) -> np.ndarray:
    dt = np.diff(imu.t)[:, None]
    inc = 0.5 * (imu.gyro[1:] + imu.gyro[:-1]) * dt
    return np.concatenate([np.zeros((1, 3)), np.cumsum(inc, axis=0)], axis=0)


def _interp3(t: np.ndarray, tp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t, tp, fp[:, i]) for i in range(3)], axis=-1)


def fitted_gain(g: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``g`` (``(..., K, 3)`` gyro rotations) scaled per axis by the non-negative least-squares gain that best
    matches ``r`` (``(K, 3)``, the flow's): ``a_j = max(0, Σ_k g_kj r_kj / Σ_k g_kj²)``."""
    den = (g * g).sum(axis=-2, keepdims=True)
    a = np.maximum((g * r).sum(axis=-2, keepdims=True), 0.0) / np.maximum(den, 1e-300)
    return g * a


def estimate_offset(
    imu: ImuData,
    s_a: np.ndarray,
    s_b: np.ndarray,
    rotvec: np.ndarray,
    search: tuple[float, float] = (-0.5, 0.5),
    coarse_step: float = 0.002,
    tol: float = 5e-5,
    keep: float = 0.9,
    orientation: str = "XYZ",
    gain: bool = False,
) -> SyncResult:
    """Offset ``τ`` (``t_video = t_imu + τ``) aligning gyro ``imu`` (camera axes) with flow rotations
    ``rotvec`` (``(K, 3)``) between video times ``s_a`` and ``s_b`` (``(K,)``); ``gain``: each candidate's gyro
    rotations scaled per axis to the flow's amplitude first (:func:`fitted_gain`, module docstring)."""
    rotvec = np.asarray(rotvec, dtype=np.float64)
    ok = np.isfinite(rotvec).all(axis=1)
    lo, hi = float(search[0]), float(search[1])
    # pairs whose gyro span is covered for every candidate offset
    ok &= (s_a - hi >= imu.t[0]) & (s_b - lo <= imu.t[-1])
    if ok.sum() < 5:
        raise InputError(
            None,
            f"sync needs at least 5 frame pairs covered by the IMU for offsets in [{lo}, {hi}] s, got {int(ok.sum())}",
        )
    sa, sb, r = s_a[ok], s_b[ok], rotvec[ok]
    cum = _cumulative(imu)
    taus = np.arange(lo, hi + 0.5 * coarse_step, coarse_step)
    costs = np.empty_like(taus)
    for i, tau in enumerate(taus):
        g = _interp3(sb - tau, imu.t, cum) - _interp3(sa - tau, imu.t, cum)
        g = fitted_gain(g, r) if gain else g
        costs[i] = _trimmed_mean(((g - r) ** 2).sum(-1), keep)
    i0 = int(np.argmin(costs))

    track = OrientationTrack.from_imu(imu)
    qa_cache: dict[float, float] = {}

    def exact(tau: float) -> float:
        if tau not in qa_cache:
            qa = track.at(sa - tau, extrapolate=True)
            qb = track.at(sb - tau, extrapolate=True)
            g = quat_log(quat_mul(quat_conj(qa), qb))
            g = fitted_gain(g, r) if gain else g
            qa_cache[tau] = float(_trimmed_mean(((g - r) ** 2).sum(-1), keep))
        return qa_cache[tau]

    a, b = taus[max(i0 - 2, 0)], taus[min(i0 + 2, len(taus) - 1)]
    gr = (math.sqrt(5) - 1) / 2
    c, d = b - gr * (b - a), a + gr * (b - a)
    while b - a > tol:
        if exact(c) < exact(d):
            b, d = d, c
            c = b - gr * (b - a)
        else:
            a, c = c, d
            d = a + gr * (b - a)
    tau = 0.5 * (a + b)
    best = exact(tau)
    med = float(np.median(costs))
    conf = float(max(0.0, 1.0 - best / med)) if med > 0 else 0.0
    return SyncResult(
        offset=float(tau),
        confidence=conf,
        cost=best,
        rms_residual_deg=float(np.degrees(math.sqrt(best))),
        n_pairs=int(ok.sum()),
        orientation=orientation,
        taus=taus,
        costs=costs,
    )


def estimate_orientation(
    imu_raw: ImuData,
    s_a: np.ndarray,
    s_b: np.ndarray,
    rotvec: np.ndarray,
    candidates: list[str] | None = None,
    **kw,
) -> list[SyncResult]:
    """Sync for every candidate orientation string (default: the 24 proper rotations), best first."""
    cands = candidates or all_orientations(proper_only=True)
    res = [estimate_offset(imu_raw.oriented(o), s_a, s_b, rotvec, orientation=o, **kw) for o in cands]
    return sorted(res, key=lambda r: r.cost)


def gyro_rates_at(imu: ImuData, s_a: np.ndarray, s_b: np.ndarray, offset: float) -> np.ndarray:
    """Mean gyro rate (rad/s, ``(K, 3)``) over each pair's span for a given offset (for plots)."""
    cum = _cumulative(imu)
    g = _interp3(s_b - offset, imu.t, cum) - _interp3(s_a - offset, imu.t, cum)
    return g / (s_b - s_a)[:, None]

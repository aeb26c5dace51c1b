"""The zoom limit's feedback: a smoother smooths less where its path would need more zoom than ``max_zoom``.

Gyroflow's "max zoom" (its ``max_zoom_iterations``, described in its ``lower_smoothing_over_zoom_limit``) as
an algorithm, re-implemented (no code copied): with a zoom limit set, the adaptive zoom never exceeds it, and
the frames whose crop would still leave the source get their smoothing lowered and the path is smoothed again:

1. ``c = 1`` per frame; plan the path; run the adaptive zoom (:class:`fwstab.warp.zoom.AdaptiveZoom`,
   ``max_zoom``); the frames infeasible at ``max_zoom`` are the ones over the limit.
2. For each of them, its need ``z_k > max_zoom`` (bisected up to :data:`NEED_CAP` times ``max_zoom``), and
   ``c_k <- c_k min(m_k / z_k, θ_i)`` with ``θ = 0.95, 0.9, 0.85, 0.8, 0.8, ...`` at iteration ``i``
   (Gyroflow's thresholds: every iteration lowers by at least 5-20 %). ``m_k = max(max_zoom, r_k)``, ``r_k``
   the need of the real camera itself at frame ``k`` (a path at the real camera, the end of smoothing less):
   a frame whose own shake (or rolling shutter) needs more than ``max_zoom`` even unsmoothed is lowered only
   while it needs more than that floor (:data:`FLOOR_TOL`), and not at all once it is there (Gyroflow's loop
   would keep pulling it to the real camera, costing the stabilization without freeing any border); a frame
   the real camera holds is lowered as long as it is over, as in Gyroflow.
3. Spread ``c`` in time (:func:`spread_limit`: a running minimum over ``±`` :data:`SPREAD_S`, then a
   forward + backward moving average with that time constant), so the smoothing changes gradually: lowered
   at single frames, it would pull the virtual camera to the real one there and back, a kink in the output
   (measured: a path jerkier than the input). Gyroflow lowers the factor per frame.
4. Re-plan with ``ctx.smoothing_limit = c`` (:meth:`fwstab.smoothing.base.Smoother.smooth_limited`: for
   ``gyroflow_default`` the max velocity of the frame is scaled by ``c_k``, for ``plain3d`` the time
   constant), re-zoom; repeat from 2 until no frame is over the limit or after ``limit_iterations`` re-plans.

Before the limit, a plan that carries a fallback path (:attr:`~fwstab.methods.contract.WarpPlan.q_fallback`:
the learned model's classical prior) is guarded by :func:`guard_zoom`: when the crop the plan's adaptive zoom
leaves (mean ``1 / zoom``) is below the fallback's, the plan's offset from the fallback is scaled by one factor
``k`` on the frames within the zoom's reach (``±2W``, :func:`~fwstab.warp.zoom.smooth_zoom`) of one zoomed more
than the fallback (spread as in step 3), ``k`` the largest that keeps the fallback's crop (bisected). So the
network's residual does not cost the clip field of view its prior would have kept, and is kept whole on a clip
where it costs none. (A per-frame bound, the plan's zoom nowhere above the fallback's, was tried first: on
validation flights it cut the residual on clips whose mean crop was already above the prior's and lost up to
1.3 dB; then a per-frame factor lowered round by round on the frames needing more than the fallback: the same
scores, but 8 rounds of every frame's bisected need took seconds per 240 frames; ``docs/research/zoom-limit.md``.)

Frames still over the limit afterwards are reported by the stabilize note as before (their crop shows
borders). Any other IMU method (the learned model, ``causal``, ``optimal``: no
:attr:`~fwstab.methods.contract.Method.limits_smoothing`) is re-planned by :func:`toward_real` instead: its
correction relative to the real camera is scaled by ``c_k`` (``q_real ⊗ exp(c_k log(q_real^-1 ⊗ q_v))``), so it
follows the real camera closer there; the IMU-free methods (``flow_only``) keep their path.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from fwstab.geometry.camera import CameraModel
from fwstab.geometry.rotations import qconj, qexp, qlog, qmul, sign_continuous
from fwstab.methods.contract import WarpPlan
from fwstab.methods.horizon import mid_row_real
from fwstab.smoothing.base import alpha_from_tau, ema, step_dt
from fwstab.warp.core import OutputLens
from fwstab.warp.zoom import (
    AdaptiveZoom,
    ZoomPolicy,
    ZoomResult,
    required_zoom,
    running_extreme,
    smoothing_window,
)

#: the lowest factor each iteration applies at least (Gyroflow's ``[0.95, 0.9, 0.85, 0.8]``, the last repeated)
THRESHOLDS = (0.95, 0.9, 0.85, 0.8)
#: s, the half-width of the running minimum and the time constant of the moving average of :func:`spread_limit`
SPREAD_S = 0.1
#: a frame's need above ``max_zoom`` is bisected up to this multiple of it (above: taken as this)
NEED_CAP = 3.0
#: a frame over the limit whose real camera itself needs more than ``max_zoom`` (by more than this fraction) is
#: re-planned only while its need exceeds that floor by more than this fraction
FLOOR_TOL = 1e-3


def lower_limit(
    limit: np.ndarray, frames: np.ndarray, need: np.ndarray, target: float | np.ndarray, iteration: int
) -> np.ndarray:
    """Step 2 (module docstring): a copy of ``limit (N,)`` with ``limit[frames] *= min(target / need,
    θ_iteration)``; ``target``: ``max_zoom``, or ``m_k`` per frame of ``frames``."""
    c = np.array(limit, dtype=np.float64)
    theta = THRESHOLDS[min(int(iteration), len(THRESHOLDS) - 1)]
    target = np.asarray(target, dtype=np.float64)
    ratio = target / np.maximum(np.asarray(need, dtype=np.float64), target)
    c[frames] *= np.minimum(ratio, theta)
    return c


def spread_limit(t: np.ndarray, limit: np.ndarray, spread_s: float = SPREAD_S) -> np.ndarray:
    """Step 3: the running minimum of ``limit`` over ``±spread_s`` (frames by the median step of ``t``), then a
    forward + backward moving average with time constant ``spread_s``; in ``(0, 1]``, 1 where nothing near
    was lowered."""
    t = np.asarray(t, dtype=np.float64)
    c = np.asarray(limit, dtype=np.float64)
    if len(t) < 2 or spread_s <= 0:
        return c.copy()
    W = int(round(spread_s / float(np.median(np.diff(t)))))
    c = running_extreme(c, W, op=np.min)
    c = ema(c, alpha_from_tau(step_dt(t), spread_s))
    return np.clip(ema(c, alpha_from_tau(step_dt(t, reverse=True), spread_s), reverse=True), 1e-6, 1.0)


#: the zoom guard's bisection steps of its factor (1/32 resolution: an adaptive zoom each)
GUARD_ROUNDS = 5
#: by how much the guarded plan's crop (mean 1 / zoom) may be below the fallback's, and a frame's zoom or need
#: above the fallback's before it counts as more
GUARD_TOL = 1e-3


@dataclass(frozen=True)
class ZoomFit:
    """The plan the zoom limit left, its zoom per frame, the number of re-plans and the frames lowered."""

    plan: WarpPlan
    zoom: np.ndarray
    infeasible: np.ndarray  # (N,) bool: the frames over the policy's reach (their crop shows borders)
    replans: int = 0
    lowered: int = 0
    guarded: int = 0
    #: (N,) the final plan's per-frame zoom need the zoom was smoothed from (:class:`~fwstab.warp.zoom.ZoomResult`'s
    #: ``required``, at most ``max_zoom``); None for a fixed zoom
    required: np.ndarray | None = None

    def note(self, method: str, max_zoom: float) -> str | None:
        lines = []
        if self.guarded:
            lines.append(f"zoom guard: {method} moved toward its fallback path on {self.guarded} frames")
        if self.replans:
            lines.append(
                f"zoom limit: {method} smoothed less on {self.lowered} frames to stay within max_zoom={max_zoom:g} "
                f"({self.replans} re-plans)"
            )
        return "; ".join(lines) or None


def guard_zoom(
    plan: WarpPlan,
    policy: AdaptiveZoom,
    camera: CameraModel,
    size: tuple[int, int],
    fps: float,
    lens: OutputLens | None = None,
    rounds: int = GUARD_ROUNDS,
) -> tuple[WarpPlan, int]:
    """``(plan, frames lowered)``: ``plan`` moved toward its ``q_fallback`` until the crop its adaptive zoom under
    ``policy`` leaves (mean ``1 / zoom``) is no more than :data:`GUARD_TOL` below the fallback's (module
    docstring; ``rounds`` bisection steps); unchanged without a fallback or when its crop is already kept.
    ``q_fallback`` is dropped from the returned plan (used up)."""
    if plan.q_fallback is None:
        return plan, 0
    w, h = size
    fb = sign_continuous(np.asarray(plan.q_fallback, dtype=np.float64))
    q0 = np.asarray(plan.q_virtual, dtype=np.float64)
    rows = np.asarray(plan.q_rows)
    zoom_of = lambda q: policy.solve(camera, q, rows, w, h, float(fps), lens=lens).zoom  # noqa: E731
    crop_fb = float(np.mean(1.0 / (z_fb := zoom_of(fb))))
    zoom = zoom_of(q0)
    if np.mean(1.0 / zoom) >= crop_fb - GUARD_TOL:  # the crop (mean 1 / zoom) kept: the plan as it is
        return replace(plan, q_fallback=None), 0
    # the frames within reach of one zoomed more than the fallback (a frame's zoom sees the needs ±2W away)
    reach = 2 * smoothing_window(float(fps), policy.smoothing_s)
    near = running_extreme((zoom > z_fb + GUARD_TOL).astype(np.float64), reach, op=np.max) > 0
    offset = qlog(qmul(qconj(fb), q0))

    def scaled(k: float) -> WarpPlan:  # the offset scaled by k there (spread as the zoom limit's factor)
        c = spread_limit(plan.t, np.where(near, k, 1.0))
        return plan.with_virtual(sign_continuous(qmul(fb, qexp(c[:, None] * offset))))

    lo, out = 0.0, scaled(0.0)  # the largest k keeping the fallback's crop, bisected (k = 0: the fallback there)
    hi = 1.0
    for _ in range(max(0, int(rounds))):
        k = 0.5 * (lo + hi)
        cand = scaled(k)
        if np.mean(1.0 / zoom_of(cand.q_virtual)) >= crop_fb - GUARD_TOL:
            lo, out = k, cand
        else:
            hi = k
    c = np.where(near, lo, 1.0)
    return replace(out, q_fallback=None), int(np.count_nonzero(c < 1.0))


def fit_zoom_limit(
    plan: WarpPlan,
    replan: Callable[[np.ndarray], WarpPlan] | None,
    policy: ZoomPolicy,
    camera: CameraModel,
    size: tuple[int, int],
    fps: float,
    lens: OutputLens | None = None,
) -> ZoomFit:
    """The zoom of ``plan`` under ``policy``, and with an :class:`AdaptiveZoom` whose ``limit_iterations > 0``
    and a ``replan(limit) -> WarpPlan`` (None: the method cannot lower its smoothing), the feedback of the
    module docstring. ``size``: the output ``(width, height)``."""
    w, h = size

    def zoom_of(p: WarpPlan) -> ZoomResult:
        return policy(camera, p.q_virtual, p.q_rows, w, h, float(fps), lens=lens)

    got = zoom_of(plan)
    runs = int(getattr(policy, "limit_iterations", 0))
    if replan is None or not isinstance(policy, AdaptiveZoom) or runs <= 0 or not got.infeasible.any():
        return ZoomFit(plan, np.asarray(got.zoom, dtype=np.float64), got.infeasible, required=got.required)
    limit = np.ones(len(plan.q_virtual))
    floor = np.full(len(plan.q_virtual), np.nan)  # the real camera's own need, where asked (a path at it)
    at_real = plan.with_virtual(np.asarray(plan.plot_real, dtype=np.float64))
    mz = float(policy.max_zoom)
    replans = 0
    for i in range(runs):
        bad = got.infeasible_frames
        if not bad.size:
            break
        new = bad[np.isnan(floor[bad])]
        if new.size:
            floor[new] = _need(policy, camera, at_real, new, w, h, lens)
        need = _need(policy, camera, plan, bad, w, h, lens)
        target = np.maximum(mz, floor[bad])
        # a frame the real camera itself holds at max_zoom stays movable (as Gyroflow's loop); one it cannot, only
        # while its need is over and above the real camera's own there
        movable = (floor[bad] <= mz * (1.0 + FLOOR_TOL)) | (need > target * (1.0 + FLOOR_TOL))
        bad, need, target = bad[movable], need[movable], target[movable]
        if not bad.size:
            break
        limit = lower_limit(limit, bad, need, target, i)
        plan = replan(spread_limit(plan.t, limit))
        got = zoom_of(plan)
        replans += 1
    zoom = np.asarray(got.zoom, dtype=np.float64)
    lowered = int(np.count_nonzero(limit < 1.0))
    return ZoomFit(plan, zoom, got.infeasible, replans, lowered, required=got.required)


def toward_real(plan: WarpPlan, rows: np.ndarray, height: int, limit: np.ndarray) -> WarpPlan:
    """``plan`` with its virtual camera moved toward the real one per frame: the correction from the real
    mid-row camera scaled by ``limit (N,)`` in ``(0, 1]`` (1: unchanged); the plot's virtual path likewise."""
    q_v = np.asarray(plan.q_virtual, dtype=np.float64)
    q_mid = mid_row_real(np.asarray(plan.q_rows, dtype=np.float64), np.asarray(rows, float), height)
    corr = qlog(qmul(qconj(q_mid), q_v))
    return plan.with_virtual(sign_continuous(qmul(q_mid, qexp(np.asarray(limit, float)[:, None] * corr))))


def _need(
    policy: AdaptiveZoom, camera: CameraModel, plan: WarpPlan, frames: np.ndarray, w: int, h: int, lens
) -> np.ndarray:
    """The zoom ``frames`` of ``plan`` need, above ``policy.max_zoom`` (at most :data:`NEED_CAP` times it)."""
    req, _ = required_zoom(
        camera,
        np.asarray(plan.q_virtual)[frames],
        np.asarray(plan.q_rows)[frames],
        width=w,
        height=h,
        min_zoom=policy.max_zoom,
        max_zoom=policy.max_zoom * NEED_CAP,
        samples_per_side=policy.samples_per_side,
        margin_px=policy.margin_px,
        tol=policy.tol,
        iterations=policy.iterations,
        lens=lens,
    )
    return np.asarray(req, dtype=np.float64)

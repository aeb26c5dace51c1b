"""``method=optimal``: the crop-budgeted camera path (:mod:`fwstab.smoothing.optimal_path`): the smoothest
virtual path (weighted angular velocity, acceleration and jerk, L2 or L1) whose output frame, at the zoom
``max_zoom``, stays inside the source for every row of every frame.

The defaults (chosen on validation flights, ``docs/research/optimal-path.md``): ``relative`` with velocity
weight 1 and no other term, the target ``follow_path: lowpass`` — the path inside the budget whose *deviation*
from the zero-phase low-pass path changes least from frame to frame. That is the SPEC's residual-jitter metric
with the low-pass path standing in for the intended one: where the budget holds the low-pass path, the output is
that path up to one constant rotation (the cost does not see it; the constraints choose it, so a constant offset
can hold what the path as is would not); where it cannot, the output leaves it by the least jitter the budget
allows. (On the 8 validation flights whose shake the budget cannot hold it is 0.23 dB on average below the same
problem solved against the ground-truth intended path, the bound no path inside the budget can beat;
``fwstab benchmark oracle``.)
``relative: false`` gives the Grundmann-style costs on the camera itself.

The constraints (:func:`crop_constraints`): the output border at ``max_zoom`` (``samples_per_side`` points per
side, corners included, :func:`fwstab.warp.zoom.border_points`) is mapped through the shared warp's geometry
(:func:`fwstab.warp.core.output_to_source`: virtual camera -> the real camera at the row the ray lands on,
rolling shutter -> the lens), each point must stay ``margin_px`` inside the source on all four sides; the
values are in pixels over the focal length ``fx`` (rad-like), their Jacobians with respect to a body-frame
rotation ``q_v ⊗ exp(x)`` by forward differences (``1e-6`` rad). The output is assumed to have the source's
aspect ratio (then the constraint does not depend on the output size). Not modelled: the lens' own field
limit (fisheye ``theta_max``), which the shared adaptive zoom still checks afterwards.

With ``horizon_lock`` / ``pitch_lock`` (``conf/stabilize.yaml``) the method levels its own path: the follow path
levelled against gravity (:func:`fwstab.methods.horizon.level_path`) becomes a target of the roll (pitch) axis with
weight ``lock_weight``, below the crop budget (a level horizon the budget cannot hold is given up where it cannot).

Frames the budget cannot hold (the slack is still positive after the last re-linearisation) follow the real
camera closer; they are named in a warning, and the shared adaptive zoom (``warp.zoom``) crops in more there.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace

import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel
from fwstab.geometry.rotations import qexp, qmul
from fwstab.methods.contract import Method, PlanContext, WarpPlan
from fwstab.methods.horizon import gravity_world, level_path
from fwstab.smoothing.gyroflow_default import GyroflowDefault
from fwstab.smoothing.lowpass import LowPass
from fwstab.smoothing.optimal_path import ConstraintFn, OptimalPathOptions, optimal_path
from fwstab.utils.ranges import frame_ranges
from fwstab.warp.core import OutputLens, output_K, output_lens, output_to_source
from fwstab.warp.zoom import border_points

log = logging.getLogger(__name__)

_FD_EPS = 1e-6

#: ``follow_path`` -> the smoother whose path (default options) is the target; None = the real camera
_FOLLOW = {"gyroflow_default": GyroflowDefault, "lowpass": LowPass, "real": None}


#: px per 640 px of source width the border points keep by default (``margin_px: null``): the border bulges
#: between the constraint's samples by an amount that grows with the resolution (0.5 px held zoom 1.1 at 640x360,
#: but needed zoom 1.102 at 1920x1080; 1.5 px there held 1.099)
MARGIN_PER_640 = 0.5


def crop_constraints(
    camera: CameraModel,
    q_rows: np.ndarray,
    max_zoom: float,
    samples_per_side: int = 8,
    margin_px: float = 0.5,
    iterations: int = 3,
    lens: OutputLens | None = None,
) -> ConstraintFn:
    """The constraint function of :func:`fwstab.smoothing.optimal_path.optimal_path` for a clip whose real
    per-row orientations are ``q_rows (N, R, 4)``: ``fn(a, b, q_v) -> (c0 (n, 4S), J (n, 4S, 3))``, for each
    of the ``S`` border points ``x - m``, ``W - 1 - m - x``, ``y - m``, ``H - 1 - m - y`` (source px of the
    point, ``m = margin_px``) divided by ``camera.fx``; ``lens``: the output's projection (None: rectilinear)."""
    K = output_K(camera, float(max_zoom))
    pts = border_points(camera.width, camera.height, samples_per_side)
    W, H, m, f = camera.width, camera.height, float(margin_px), float(camera.fx)
    eye = np.eye(3) * _FD_EPS

    def values(p: np.ndarray) -> np.ndarray:
        x, y = p[..., 0], p[..., 1]
        return np.concatenate([x - m, W - 1 - m - x, y - m, H - 1 - m - y], axis=-1) / f

    def fn(a: int, b: int, q_v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = b - a
        qv = np.concatenate([q_v[None], qmul(q_v[None], qexp(eye)[:, None])], axis=0)  # (4, n, 4)
        qr = np.broadcast_to(q_rows[a:b][None], (4, *q_rows[a:b].shape))
        src = output_to_source(
            pts,
            K,
            qv.reshape(4 * n, 4),
            qr.reshape(4 * n, *qr.shape[2:]),
            camera,
            iterations,
            extrapolate_rows=True,
            lens=lens,
        )
        v = values(src).reshape(4, n, -1)
        v = np.where(np.isfinite(v), v, -1.0)
        J = np.stack([(v[k + 1] - v[0]) / _FD_EPS for k in range(3)], axis=-1)
        return v[0], J

    return fn


class Optimal(Method):
    """Config target (``conf/method/optimal.yaml``); the keys are :class:`OptimalPathOptions`' (windows in
    seconds here) plus the crop budget ``max_zoom`` and the constraint sampling."""

    uses_imu = True
    levels_itself = True

    def __init__(
        self,
        *,
        max_zoom: float = 1.1,
        velocity: float = 1.0,
        acceleration: float = 0.0,
        jerk: float = 0.0,
        follow: float = 0.0,
        follow_path: str = "lowpass",
        relative: bool = True,
        lock_weight: float = 1.0,
        norm: str = "l2",
        window_s: float = 4.0,
        overlap_s: float = 1.0,
        iterations: int = 6,
        samples_per_side: int = 12,
        margin_px: float | None = None,
        slack_weight: float = 1.0e8,
    ) -> None:
        if not float(max_zoom) >= 1.0:
            raise InputError(None, f"method.max_zoom must be >= 1 (1 = no crop), got {max_zoom}")
        if follow_path not in _FOLLOW:
            raise InputError(None, f"method.follow_path must be one of {', '.join(_FOLLOW)}, got {follow_path!r}")
        if norm not in ("l1", "l2"):
            raise InputError(None, f"method.norm must be l1 or l2, got {norm!r}")
        for k, val in (("velocity", velocity), ("acceleration", acceleration), ("jerk", jerk), ("follow", follow)):
            if not float(val) >= 0:
                raise InputError(None, f"method.{k} must be >= 0, got {val}")
        if not (float(window_s) > 0 and 0 <= float(overlap_s) < float(window_s)):
            raise InputError(
                None, f"method.window_s must be > 0 and 0 <= overlap_s < window_s, got {window_s}, {overlap_s}"
            )
        if int(iterations) < 1 or int(samples_per_side) < 2:
            raise InputError(None, "method.iterations must be >= 1 and method.samples_per_side >= 2")
        self.max_zoom = float(max_zoom)
        self.weights = (float(velocity), float(acceleration), float(jerk))
        self.follow = float(follow)
        self.follow_path = follow_path
        self.relative = bool(relative)
        if not float(lock_weight) >= 0:
            raise InputError(None, f"method.lock_weight must be >= 0, got {lock_weight}")
        self.lock_weight = float(lock_weight)
        self.norm = norm
        self.window_s, self.overlap_s = float(window_s), float(overlap_s)
        self.iterations = int(iterations)
        self.samples_per_side = int(samples_per_side)
        if margin_px is not None and not float(margin_px) >= 0:
            raise InputError(None, f"method.margin_px must be >= 0 or null, got {margin_px}")
        self.margin_px = None if margin_px is None else float(margin_px)
        self.slack_weight = float(slack_weight)
        #: after :meth:`plan`: solver seconds, frames the budget could not hold (clip indices)

    @property
    def name(self) -> str:
        return "Optimal"

    def options(self, fps: float) -> OptimalPathOptions:
        """The solver options at ``fps`` (windows converted to frames)."""
        window = max(8, int(round(self.window_s * fps)))
        overlap = min(int(round(self.overlap_s * fps)), window - 5)
        v, a, j = self.weights
        return OptimalPathOptions(
            velocity=v,
            acceleration=a,
            jerk=j,
            follow=self.follow,
            relative=self.relative,
            norm=self.norm,
            window=window,
            overlap=overlap,
            iterations=self.iterations,
            slack_weight=self.slack_weight,
        )

    def plan(self, ctx: PlanContext) -> WarpPlan:
        real = ctx.real_path()
        src = ctx.source
        lens = output_lens(src.camera, ctx.lens_correction)  # the budget in the output's own projection
        margin = MARGIN_PER_640 * src.camera.width / 640.0 if self.margin_px is None else self.margin_px
        fn = crop_constraints(src.camera, real.q_rows, self.max_zoom, self.samples_per_side, margin, lens=lens)
        t0 = time.perf_counter()
        hl, pl = float(ctx.horizon_lock), float(ctx.pitch_lock)
        locking = hl > 0 or pl > 0
        target = None
        smoother = _FOLLOW[self.follow_path]
        if smoother is not None and (self.follow > 0 or self.relative or locking):
            target = smoother().smooth(real.t, real.q_mid)
        opts = self.options(float(src.fps))
        if locking:  # the levelled follow path, strongly weighted on the locked axes (below the crop budget)
            base = real.q_mid if target is None else target
            target = level_path(base, gravity_world(ctx, real.t, real.q_mid), hl, pl)
            w = self.lock_weight
            opts = replace(opts, follow_axes=(w if pl > 0 else 0.0, 0.0, w if hl > 0 else 0.0))
        res = optimal_path(real.q_mid, fn, opts, target)
        seconds = time.perf_counter() - t0
        bad = np.flatnonzero(res.violation * src.camera.fx > 0.5) + ctx.frames[0]
        n = len(real.t)
        log.info(f"optimal: {n} frames in {res.windows} window(s), {1e3 * seconds / max(n, 1):.1f} ms per frame")
        if bad.size:
            log.warning(
                f"optimal: max_zoom={self.max_zoom:g} cannot keep frame(s) {frame_ranges(bad)} inside the "
                "source: the path follows the real camera closer there and the adaptive zoom crops more"
            )
        q_v = res.q_virtual
        plan = WarpPlan(real.t, q_v, real.q_rows, real.q_mid, q_v, ctx.intended(real.t, real.q_mid))
        return replace(plan, unheld=bad)

    def __repr__(self) -> str:
        v, a, j = self.weights
        return f"Optimal(max_zoom={self.max_zoom}, velocity={v}, acceleration={a}, jerk={j}, norm={self.norm!r})"

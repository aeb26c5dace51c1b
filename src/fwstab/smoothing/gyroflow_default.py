"""Gyroflow's default smoothing ("Default" algorithm, ``smoothing/default_algo.rs``), re-implemented.

Written from the algorithm as Gyroflow describes it in the header of that file and its parameter list (no code
copied). It is Plain 3D smoothing (forward + backward slerp exponential smoothing, :mod:`.plain3d`) whose
per-sample weight moves with the angular speed, run twice:

1. **Speed.** Per sample, the angle of the rotation from the previous sample divided by the step, in deg/s
   (``per_axis``: the magnitude of each camera-axis component separately).
2. **Smooth the speed** with a forward then backward exponential moving average at the fast time constant
   (``alpha_0_1s`` = 0.1 s).
3. **Normalise** by the "max velocity" ``500 deg/s * smoothness`` (``smoothness`` default 0.5), halved when
   the second pass is on ("to get similar max zoom as without second pass"): ``r = speed / v_max``, so with
   the defaults ``r = 1`` at 125 deg/s.
4. **First pass.** Forward + backward slerp smoothing with a per-sample weight interpolated *linearly in α*
   between the slow and the fast time constant: ``α = α_slow (1 - r) + α_fast r``, where
   ``α_slow = 1 - exp(-Δt / max_smoothness)`` (1 s) and ``α_fast = 1 - exp(-Δt / alpha_0_1s)`` (0.1 s);
   extrapolated for ``r > 1`` (faster than 0.1 s) and capped at ``α = 1`` (follow the input). Slow motion is
   thus smoothed with a ~1 s time constant, motion at ``v_max`` with 0.1 s, faster motion even less.
5. **Distance.** Per sample the angle between the first-pass result and the raw orientation; divided by its
   maximum; values below 0.5 set to 0 (only the places where the virtual camera strays far from the real one
   count); smoothed forward + backward with the 0.1 s moving average; divided by its new maximum and mapped
   to ``[0.5, 1]`` by ``d <- (d + 1) / 2``.
6. **Second pass.** Forward + backward slerp smoothing *of the first-pass result* with
   ``α = α_slow (1 - r d) + α_fast r d``: where the first pass strayed far (``d ≈ 1``) the same speed-driven
   weight, elsewhere (``d = 0.5``) the speed counts half, i.e. smoother.

Differences from Gyroflow, all deliberate:

- Gyroflow smooths its gyro-rate quaternion stream with one mean sample rate; here the input is one
  orientation per video frame (the interface of :class:`~fwstab.smoothing.base.Smoother`) and every ``α``
  comes from that step's own ``Δt`` (``1 - exp(-Δt / τ)``), so the time constants mean the same seconds at
  any frame rate. The speed is the mean over a frame interval (wing beats up to ``fps / 2`` are measured).
- The first sample's speed is the second's (Gyroflow sets it to 0; after step 2 the difference is tiny).
- When a normalising maximum is 0 (a perfectly still path) the distance is 0 (Gyroflow divides by zero).
- ``per_axis`` uses the rotation-vector components of the relative rotation in camera axes
  (x = pitch, y = yaw, z = roll) where Gyroflow uses Euler angles of it (equal to first order), and each
  step is ``s <- s ⊗ exp(α ⊙ log(s^-1 ⊗ q))``.
- Keyframed parameters, "only within trim range" and video-speed scaling are not implemented.
- The zoom limit's per-frame factor (Gyroflow's ``smoothing_fov_limit_per_frame``, :meth:`smooth_limited`)
  scales the max velocity as Gyroflow does; the lens field-of-view factor that also scales it there is not
  used (the max velocity is the same for every lens).

Defaults are Gyroflow's: smoothness 0.5, max smoothness 1.0 s, max smoothness at high velocity 0.1 s, second
pass on, per-axis off, per-axis smoothness 0.5.
"""

from __future__ import annotations

import numpy as np

from fwstab.geometry.rotations import qconj, qlog, qmul
from fwstab.smoothing.base import Smoother, alpha_from_tau, as_path, axis_pass, check_limit, ema, slerp_pass, step_dt

MAX_VELOCITY_DEG_S = 500.0


class GyroflowDefault(Smoother):
    """Gyroflow's default smoothing (see the module docstring for the algorithm).

    Args:
        smoothness: main slider (0.001..1); the speed at which the fast time constant applies is
            ``max_velocity_deg_s * smoothness`` (halved with ``second_pass``).
        max_smoothness: time constant (s) for still / slow motion ("Max smoothness", default 1 s).
        alpha_0_1s: time constant (s) at the max velocity ("Max smoothness at high velocity", 0.1 s).
        second_pass: run the distance-weighted second pass (Gyroflow: always on).
        per_axis: separate speeds and weights per camera axis with ``smoothness_pitch`` (x),
            ``smoothness_yaw`` (y), ``smoothness_roll`` (z).
        max_velocity_deg_s: Gyroflow's constant 500 deg/s.
    """

    def __init__(
        self,
        smoothness: float = 0.5,
        max_smoothness: float = 1.0,
        alpha_0_1s: float = 0.1,
        second_pass: bool = True,
        per_axis: bool = False,
        smoothness_pitch: float = 0.5,
        smoothness_yaw: float = 0.5,
        smoothness_roll: float = 0.5,
        max_velocity_deg_s: float = MAX_VELOCITY_DEG_S,
    ) -> None:
        for name, v in (
            ("smoothness", smoothness),
            ("smoothness_pitch", smoothness_pitch),
            ("smoothness_yaw", smoothness_yaw),
            ("smoothness_roll", smoothness_roll),
            ("max_smoothness", max_smoothness),
            ("alpha_0_1s", alpha_0_1s),
            ("max_velocity_deg_s", max_velocity_deg_s),
        ):
            if not float(v) > 0:
                raise ValueError(f"GyroflowDefault: {name} must be > 0, got {v}")
        self.smoothness = float(smoothness)
        self.max_smoothness = float(max_smoothness)
        self.alpha_0_1s = float(alpha_0_1s)
        self.second_pass = bool(second_pass)
        self.per_axis = bool(per_axis)
        self.smoothness_pitch = float(smoothness_pitch)
        self.smoothness_yaw = float(smoothness_yaw)
        self.smoothness_roll = float(smoothness_roll)
        self.max_velocity_deg_s = float(max_velocity_deg_s)

    # ------------------------------------------------------------------------------------------ steps
    def max_velocity(self) -> np.ndarray:
        """Speed (deg/s) at which the weight reaches the fast time constant: ``(1,)`` or ``(3,)`` per axis."""
        if self.per_axis:
            s = np.array([self.smoothness_pitch, self.smoothness_yaw, self.smoothness_roll])
        else:
            s = np.array([self.smoothness])
        v = self.max_velocity_deg_s * s
        return v * 0.5 if self.second_pass else v

    def speed_ratio(self, t: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Steps 1-3: smoothed speed over the max velocity, ``(N, 1)`` or ``(N, 3)``."""
        rates = qlog(qmul(qconj(q[:-1]), q[1:])) / np.diff(t)[:, None]  # body frame, rad/s
        speed = np.abs(rates) if self.per_axis else np.linalg.norm(rates, axis=1, keepdims=True)
        speed = np.degrees(np.concatenate([speed[:1], speed], axis=0))
        speed = ema(speed, alpha_from_tau(step_dt(t), self.alpha_0_1s))
        speed = ema(speed, alpha_from_tau(step_dt(t, reverse=True), self.alpha_0_1s), reverse=True)
        return speed / self.max_velocity()[None, :]

    def _pass_pair(self, t: np.ndarray, q: np.ndarray, ratio: np.ndarray) -> np.ndarray:
        """Forward + backward pass with ``α = α_slow (1 - ratio) + α_fast ratio`` (capped to [0, 1])."""
        out = q
        for reverse in (False, True):
            dt = step_dt(t, reverse)[:, None]
            a_slow = alpha_from_tau(dt, self.max_smoothness)
            a_fast = alpha_from_tau(dt, self.alpha_0_1s)
            alpha = np.clip(a_slow * (1.0 - ratio) + a_fast * ratio, 0.0, 1.0)
            out = axis_pass(out, alpha, reverse) if self.per_axis else slerp_pass(out, alpha[:, 0], reverse)
        return out

    def distance_weight(self, t: np.ndarray, q_raw: np.ndarray, q_smooth: np.ndarray) -> np.ndarray:
        """Step 5: the distance weight in ``[0.5, 1]``, ``(N, 1)`` or ``(N, 3)``."""
        rel = qlog(qmul(qconj(q_raw), q_smooth))
        d = np.abs(rel) if self.per_axis else np.linalg.norm(rel, axis=1, keepdims=True)
        d = _normalise(d)
        d[d < 0.5] = 0.0
        d = ema(d, alpha_from_tau(step_dt(t), self.alpha_0_1s))
        d = ema(d, alpha_from_tau(step_dt(t, reverse=True), self.alpha_0_1s), reverse=True)
        return (_normalise(d) + 1.0) / 2.0

    limits_smoothing = True

    def smooth(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray:
        return self._smooth(t, q_real, None)

    def smooth_limited(self, t: np.ndarray, q_real: np.ndarray, limit: np.ndarray) -> np.ndarray:
        """As Gyroflow's zoom limit: the max velocity of frame ``k`` is scaled by ``limit_k``, so the same
        speed counts as faster there (both passes)."""
        t, q = as_path(t, q_real)
        return self._smooth(t, q, check_limit(limit, len(q)))

    def _smooth(self, t: np.ndarray, q_real: np.ndarray, limit: np.ndarray | None) -> np.ndarray:
        t, q = as_path(t, q_real)
        if len(q) < 2:
            return q
        ratio = self.speed_ratio(t, q)
        if limit is not None:
            ratio = ratio / limit[:, None]
        first = self._pass_pair(t, q, ratio)
        if not self.second_pass:
            return first
        return self._pass_pair(t, first, ratio * self.distance_weight(t, q, first))

    def effective_time_constant(self, speed_deg_s: np.ndarray | float, dt: float = 1 / 60) -> np.ndarray:
        """Time constant (s) of one first-pass step at a (smoothed) speed, for documentation and tests:
        ``-Δt / ln(1 - α(r))`` (0 where ``α`` reaches 1)."""
        r = np.asarray(speed_deg_s, dtype=np.float64)[..., None] / self.max_velocity()
        a = alpha_from_tau(dt, self.max_smoothness) * (1 - r) + alpha_from_tau(dt, self.alpha_0_1s) * r
        a = np.clip(a, 1e-300, 1.0)
        with np.errstate(divide="ignore"):
            tau = np.where(a >= 1.0, 0.0, -dt / np.log1p(-np.minimum(a, 1 - 1e-16)))
        return tau[..., 0] if tau.shape[-1] == 1 else tau

    def __repr__(self) -> str:
        return (
            f"GyroflowDefault(smoothness={self.smoothness}, max_smoothness={self.max_smoothness}, "
            f"alpha_0_1s={self.alpha_0_1s}, second_pass={self.second_pass}, per_axis={self.per_axis})"
        )


def _normalise(d: np.ndarray) -> np.ndarray:
    """Divide each column by its maximum (a column whose maximum is 0 stays 0)."""
    m = d.max(axis=0, keepdims=True)
    return np.where(m > 0, d / np.where(m > 0, m, 1.0), 0.0)

"""The interface of the classical virtual-camera methods, and the numpy quaternion tools they share.

Conventions (SPEC 2):

- a path is sampled once per video frame: ``t (N,)`` is the frame's **mid-row read-out time** (float64
  seconds, video clock: ``t_start + (H - 1) / 2 / H * readout``, see
  :func:`fwstab.geometry.rolling_shutter.mid_row_time`) and ``q_real (N, 4)`` the real camera's orientation at
  that time (``(w, x, y, z)``, unit norm, camera-to-world: ``v_world = R(q) v_cam``);
- :meth:`Smoother.smooth` returns the **virtual** (stabilized) camera ``q_virtual (N, 4)`` in the same world
  frame, same conventions. The warp (:mod:`fwstab.warp.core`) renders output frame ``i`` with
  ``q_virtual[i]`` and the real per-row orientations of source frame ``i``; the correction relative to the
  real camera is ``q_real^-1 ⊗ q_virtual`` (:func:`relative_to_real`), the quantity the network predicts;
- outputs are float64, sign-continuous (consecutive quaternions have a non-negative dot product) and
  deterministic (no randomness anywhere);
- everything is numpy float64. The exponential smoothers are inherently sequential; their per-frame loop runs
  on Python floats with a closed-form slerp (no per-frame numpy overhead), everything else is vectorised.

Exponential smoothing on the rotation group (Gyroflow's "Plain 3D" building block): with
``α_k = 1 - exp(-Δt_k / τ)`` a forward pass is ``s_0 = q_0``, ``s_k = slerp(s_{k-1}, q_k, α_k)``; a backward
pass runs the same recursion from the last sample to the first. For a rotation about one fixed axis slerp is
linear in the angle, so a pass is exactly the first-order low-pass ``y_k = y_{k-1} + α (x_k - y_{k-1})``:
after one time constant a step has risen to ``1 - 1/e = 63.2 %`` (exactly, for uniform ``Δt``). Forward then
backward is a zero-phase filter with the symmetric two-sided kernel ``∝ (1 - α)^{|n|}``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from fwstab.geometry.rotations import relative_to_real, sign_continuous


def as_path(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate a per-frame path: ``t (N,)`` strictly increasing, ``q (N, 4)`` finite; returns float64 copies
    with ``q`` normalised and sign-continuous."""
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"q must be (N, 4), got {q.shape}")
    if len(t) != len(q):
        raise ValueError(f"t has {len(t)} samples but q has {len(q)}")
    if not np.all(np.isfinite(q)) or not np.all(np.isfinite(t)):
        raise ValueError("path contains non-finite values")
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        raise ValueError("frame times must be strictly increasing")
    n = np.linalg.norm(q, axis=1, keepdims=True)
    if np.any(n < 1e-9):
        raise ValueError("zero quaternion in path")
    return t, sign_continuous(q / n)


# ------------------------------------------------------------------------------- exponential smoothing


def alpha_from_tau(dt: np.ndarray | float, tau: np.ndarray | float) -> np.ndarray:
    """Per-step weight ``1 - exp(-dt / tau)`` of a first-order low-pass with time constant ``tau`` (s);
    ``tau <= 0`` gives 1 (no smoothing)."""
    dt = np.asarray(dt, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)
    safe = np.where(tau > 0, tau, 1.0)
    return np.where(tau > 0, -np.expm1(-dt / safe), 1.0)


def step_dt(t: np.ndarray, reverse: bool = False) -> np.ndarray:
    """``Δt (N,)`` of the step *into* each sample for a pass in the given direction: forward,
    ``Δt_k = t_k - t_{k-1}``; backward, ``Δt_k = t_{k+1} - t_k``. The pass's first sample (which has no
    step) gets its neighbour's value."""
    t = np.asarray(t, dtype=np.float64)
    if len(t) < 2:
        return np.ones(len(t))
    d = np.diff(t)
    return np.concatenate([d, d[-1:]]) if reverse else np.concatenate([d[:1], d])


def slerp_pass(q: np.ndarray, alpha: np.ndarray | float, reverse: bool = False) -> np.ndarray:
    """One exponential-smoothing pass on the rotation group: ``s_0 = q_0``, ``s_k = slerp(s_{k-1}, q_k,
    α_k)`` (``reverse``: from the last sample to the first). ``α (N,)`` (or a scalar) is clipped to
    ``[0, 1]``; ``α_k`` is used when stepping *into* sample ``k``.

    slerp in closed form: with ``θ`` the angle between the two unit 4-vectors (``2 atan2(|a - b|, |a + b|)``,
    accurate at small angles), ``slerp(a, b, α) = (sin((1 - α) θ) a + sin(α θ) b) / sin θ`` after flipping
    ``b`` onto ``a``'s hemisphere; below ``θ = 1e-9`` it is the (then exact to 1e-18) linear blend.
    """
    q = np.asarray(q, dtype=np.float64)
    n = len(q)
    if n == 0:
        return q.copy()
    a = np.clip(np.broadcast_to(np.asarray(alpha, dtype=np.float64), (n,)), 0.0, 1.0).tolist()
    rows = q.tolist()
    order = range(n - 1, -1, -1) if reverse else range(n)
    out: list[list[float]] = [[]] * n
    sw = sx = sy = sz = 0.0
    first = True
    atan2, sin, sqrt = math.atan2, math.sin, math.sqrt
    for k in order:
        bw, bx, by, bz = rows[k]
        if first:
            sw, sx, sy, sz = bw, bx, by, bz
            first = False
        else:
            if sw * bw + sx * bx + sy * by + sz * bz < 0.0:
                bw, bx, by, bz = -bw, -bx, -by, -bz
            dw, dx, dy, dz = sw - bw, sx - bx, sy - by, sz - bz
            pw, px, py, pz = sw + bw, sx + bx, sy + by, sz + bz
            dn = sqrt(dw * dw + dx * dx + dy * dy + dz * dz)
            th = 2.0 * atan2(dn, sqrt(pw * pw + px * px + py * py + pz * pz))
            ak = a[k]
            if th < 1e-9:
                c0, c1 = 1.0 - ak, ak
            else:
                st = sin(th)
                c0, c1 = sin((1.0 - ak) * th) / st, sin(ak * th) / st
            sw, sx, sy, sz = c0 * sw + c1 * bw, c0 * sx + c1 * bx, c0 * sy + c1 * by, c0 * sz + c1 * bz
            inv = 1.0 / sqrt(sw * sw + sx * sx + sy * sy + sz * sz)
            sw, sx, sy, sz = sw * inv, sx * inv, sy * inv, sz * inv
        out[k] = [sw, sx, sy, sz]
    return np.asarray(out, dtype=np.float64)


def axis_pass(q: np.ndarray, alpha: np.ndarray, reverse: bool = False) -> np.ndarray:
    """Per-axis variant of :func:`slerp_pass`: ``s_k = s_{k-1} ⊗ exp(α_k ⊙ log(s_{k-1}^-1 ⊗ q_k))`` with one
    weight per camera axis, ``α (N, 3)`` (x = pitch, y = yaw, z = roll). Equal weights give slerp."""
    q = np.asarray(q, dtype=np.float64)
    n = len(q)
    if n == 0:
        return q.copy()
    a = np.clip(np.broadcast_to(np.asarray(alpha, dtype=np.float64), (n, 3)), 0.0, 1.0).tolist()
    rows = q.tolist()
    order = range(n - 1, -1, -1) if reverse else range(n)
    out: list[list[float]] = [[]] * n
    sw = sx = sy = sz = 0.0
    first = True
    atan2, sin, cos, sqrt = math.atan2, math.sin, math.cos, math.sqrt
    for k in order:
        bw, bx, by, bz = rows[k]
        if first:
            sw, sx, sy, sz = bw, bx, by, bz
            first = False
        else:
            # d = s^-1 ⊗ b, on the w >= 0 hemisphere
            dw = sw * bw + sx * bx + sy * by + sz * bz
            dx = sw * bx - sx * bw - sy * bz + sz * by
            dy = sw * by + sx * bz - sy * bw - sz * bx
            dz = sw * bz - sx * by + sy * bx - sz * bw
            if dw < 0.0:
                dw, dx, dy, dz = -dw, -dx, -dy, -dz
            nv = sqrt(dx * dx + dy * dy + dz * dz)
            if nv >= 1e-15:  # else s already equals b
                scale = 2.0 * atan2(nv, dw) / nv  # log: rotation vector = scale * (dx, dy, dz)
                ax, ay, az = a[k]
                rx, ry, rz = ax * scale * dx, ay * scale * dy, az * scale * dz
                ang = sqrt(rx * rx + ry * ry + rz * rz)
                if ang < 1e-12:
                    ew, es = 1.0, 0.5
                else:
                    ew, es = cos(0.5 * ang), sin(0.5 * ang) / ang
                ex, ey, ez = rx * es, ry * es, rz * es
                sw, sx, sy, sz = (
                    sw * ew - sx * ex - sy * ey - sz * ez,
                    sw * ex + sx * ew + sy * ez - sz * ey,
                    sw * ey - sx * ez + sy * ew + sz * ex,
                    sw * ez + sx * ey - sy * ex + sz * ew,
                )
                inv = 1.0 / sqrt(sw * sw + sx * sx + sy * sy + sz * sz)
                sw, sx, sy, sz = sw * inv, sx * inv, sy * inv, sz * inv
        out[k] = [sw, sx, sy, sz]
    return np.asarray(out, dtype=np.float64)


def ema(x: np.ndarray, alpha: np.ndarray | float, reverse: bool = False) -> np.ndarray:
    """Scalar (or per-column) exponential moving average ``y_0 = x_0``, ``y_k = (1 - α_k) y_{k-1} + α_k
    x_k`` (``reverse``: last to first), ``x (N,)`` or ``(N, D)``."""
    x = np.asarray(x, dtype=np.float64)
    n = len(x)
    if n == 0:
        return x.copy()
    a = np.clip(np.broadcast_to(np.asarray(alpha, dtype=np.float64), (n,)), 0.0, 1.0)
    if x.ndim == 1:
        xs, al = x.tolist(), a.tolist()
        out = [0.0] * n
        order = range(n - 1, -1, -1) if reverse else range(n)
        y = None
        for k in order:
            y = xs[k] if y is None else y + al[k] * (xs[k] - y)
            out[k] = y
        return np.asarray(out)
    return np.stack([ema(x[:, j], a, reverse) for j in range(x.shape[1])], axis=1)


def check_limit(limit: np.ndarray, n: int) -> np.ndarray:
    """``limit`` as ``(n,)`` float64 in ``(0, 1]`` (:meth:`Smoother.smooth_limited`), else ValueError."""
    c = np.asarray(limit, dtype=np.float64).reshape(-1)
    if c.shape != (n,) or not np.all((c > 0) & (c <= 1)):
        raise ValueError(f"smoothing limit: need {n} values in (0, 1], got shape {c.shape}")
    return c


def forward_backward(t: np.ndarray, q: np.ndarray, tau: float | np.ndarray) -> np.ndarray:
    """Forward then backward :func:`slerp_pass` with time constant ``tau`` (s, scalar or per frame)."""
    fwd = slerp_pass(q, alpha_from_tau(step_dt(t), tau))
    return slerp_pass(fwd, alpha_from_tau(step_dt(t, reverse=True), tau), reverse=True)


# ------------------------------------------------------------------------------------------ interface


class Smoother(ABC):
    """A classical virtual-camera method: per-frame real orientations in, virtual orientations out.

    ``smooth(t, q_real)``: ``t (N,)`` frame mid-row times (s, strictly increasing), ``q_real (N, 4)`` the real
    camera orientation at those times (camera-to-world, ``(w, x, y, z)``); returns ``q_virtual (N, 4)``
    (float64, sign-continuous) in the same world frame. Implementations are deterministic and keep no state
    between calls.
    """

    @property
    def name(self) -> str:
        return type(self).__name__

    #: whether :meth:`smooth_limited` lowers the smoothing per frame (the zoom limit's feedback,
    #: :mod:`fwstab.stabilize.zoom_limit`)
    limits_smoothing: bool = False

    @abstractmethod
    def smooth(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray:
        """Virtual orientations ``(N, 4)`` for the real path ``(t, q_real)``."""

    def stream(self) -> PathStream | None:
        """A :class:`PathStream` giving exactly :meth:`smooth`'s output when fed the path in chunks, or None
        (the default): the smoother needs the whole path (a forward-backward filter, a global normalisation)."""
        return None

    def smooth_limited(self, t: np.ndarray, q_real: np.ndarray, limit: np.ndarray) -> np.ndarray:
        """:meth:`smooth` with the smoothing lowered per frame: ``limit (N,)`` in ``(0, 1]`` (1 = as
        :meth:`smooth`, smaller = the virtual camera follows the real one closer there; Gyroflow's
        ``smoothing_fov_limit_per_frame``). Only for a smoother with :attr:`limits_smoothing`."""
        raise NotImplementedError(f"{self.name} cannot lower its smoothing per frame")

    def __call__(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray:
        return self.smooth(t, q_real)

    def corrections(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray:
        """``q_real^-1 ⊗ q_virtual`` per frame (see :func:`relative_to_real`)."""
        _, q = as_path(t, q_real)
        return relative_to_real(q, self.smooth(t, q))


class PathStream(ABC):
    """A smoother fed the real path chunk by chunk, as a live mode receives it (:meth:`Smoother.stream`).

    :meth:`push` takes the next frames' mid-row times ``t (n,)`` (continuing strictly increasing) and real
    orientations ``q (n, 4)`` and returns the virtual orientations ``(m, 4)`` of the frames that became final,
    in order (each frame once); :meth:`finish` returns the rest once the path has ended. Frame ``k`` is final
    once frame ``k + lookahead`` has been pushed. Fed any chunking, the concatenated outputs equal the
    smoother's :meth:`Smoother.smooth` on the whole path."""

    lookahead: int = 0

    @abstractmethod
    def push(self, t: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Virtual orientations of the frames now final (possibly none: ``(0, 4)``)."""

    @abstractmethod
    def finish(self) -> np.ndarray:
        """Virtual orientations of the frames not yet returned."""

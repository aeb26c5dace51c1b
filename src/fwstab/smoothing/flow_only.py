"""IMU-free paths: the camera path from optical-flow rotations alone, then smoothed (the ``flow_only`` method,
:mod:`fwstab.methods.flow_only`; SPEC 9 baseline).

**Real path.** The flow between frames ``k`` and ``k + 1`` gives the body-frame rotation ``r_k`` (rotation
vector, :func:`fwstab.motion.rotation.rotation_from_flow`: ``q_{k+1} = q_k ⊗ exp(r_k)``, the same quantity a
gyro integrates). Chaining them, ``q_flow_0 = q0`` (identity: the first frame's camera *is* the world frame),
``q_flow_{k+1} = q_flow_k ⊗ exp(r_k)``, gives a path that is right locally but **drifts**: every flow fit's
error (noise, parallax from translation, moving objects, rolling shutter) accumulates as a random walk, plus a
bias when the scene is not at infinity. There is no absolute reference (no gravity, no gyro) to pull it back.

**Virtual path.** ``v = smoother.smooth(t, q_flow)`` with any IMU smoother (``flow_only`` defaults to
:class:`~fwstab.smoothing.gyroflow_default.GyroflowDefault`, so ``flow_only`` and ``gyroflow_default`` differ only in
where the real path comes from). ``v`` lives in the same
drifting frame as ``q_flow``; neither is meaningful on its own.

**What the warp needs.** Only the virtual camera *relative to the real one*,
``Δ_k = q_flow_k^-1 ⊗ v_k``: the smoother is a local low-pass, so a slow drift of ``q_flow`` shows up equally
in ``v`` and cancels in ``Δ_k``, which depends only on the flow rotations within a few time constants of
frame ``k``. The warp then takes the real camera of frame ``k`` at its mid row as the world frame: real rows
``q_rows = identity`` (global shutter) or the rows' small rotations about the mid row estimated from the flow
rate (:func:`flow_row_orientations`, rolling shutter), and ``q_virtual = Δ_k``. This is exactly the warp with
``q_virtual = v_k`` and ``q_rows = q_flow_k ⊗ rows`` (the world frame cancels in ``R(q_row)^T R(v)``), and the
same form as the network's output (a correction relative to the real camera). :meth:`FlowPath.warp_inputs`
returns the pair.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fwstab.geometry.rolling_shutter import mid_row_time, row_times
from fwstab.geometry.rotations import qexp, relative_to_real, sign_continuous
from fwstab.imu.integrate import cumulative_quat_product
from fwstab.smoothing.base import Smoother


def integrate_rotations(rotvecs: np.ndarray, q0: np.ndarray | None = None) -> np.ndarray:
    """``(N, 4)`` orientations from ``N - 1`` body-frame inter-frame rotations ``(N-1, 3)`` (rad):
    ``q_0 = q0`` (default identity), ``q_{k+1} = q_k ⊗ exp(r_k)``."""
    r = np.asarray(rotvecs, dtype=np.float64).reshape(-1, 3)
    start = np.array([1.0, 0.0, 0.0, 0.0]) if q0 is None else np.asarray(q0, dtype=np.float64).reshape(4)
    steps = np.concatenate([start[None] / np.linalg.norm(start), qexp(r)], axis=0)
    q = cumulative_quat_product(np.asarray(steps, dtype=np.float64))
    return sign_continuous(q)


def rescale_to_mid_rows(
    rotvecs: np.ndarray, t_start: np.ndarray, rows: np.ndarray | None, height: int, readout: float
) -> np.ndarray:
    """Rotations between the frames' mid-row times from rotations fitted between read-out times.

    A flow fit relies on rows ``rows[k] = (row_a, row_b)`` (fractions of the height, from
    :func:`fwstab.motion.rotation.clip_flow_rotations`), i.e. spans ``t_k + row_a readout`` to
    ``t_{k+1} + row_b readout``; assuming a constant rate over the pair it is rescaled to the mid-row span.
    ``rows=None`` or ``readout=0`` returns the input.
    """
    r = np.asarray(rotvecs, dtype=np.float64).reshape(-1, 3)
    if rows is None or readout == 0:
        return r
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, 2)
    ts = np.asarray(t_start, dtype=np.float64)
    span = (ts[1:] + rows[:, 1] * readout) - (ts[:-1] + rows[:, 0] * readout)
    tm = mid_row_time(ts, height, readout)
    return r * (np.diff(tm) / span)[:, None]


def flow_row_orientations(
    t: np.ndarray, rotvecs: np.ndarray, height: int, readout: float, rows: np.ndarray | None = None
) -> np.ndarray:
    """Per-row real orientations ``(N, R, 4)`` of each frame *relative to its mid row* (identity there),
    from the flow rate: ``exp(ω_k (t_row - t_mid))`` with ``ω_k`` the mean of the body rates of the pairs
    either side of frame ``k`` (one-sided at the ends). ``t (N,)`` mid-row times, ``rows`` default all rows
    (SPEC 2 row timing). ``readout = 0`` gives identities (global shutter)."""
    t = np.asarray(t, dtype=np.float64)
    r = np.asarray(rotvecs, dtype=np.float64).reshape(-1, 3)
    rows = np.arange(height, dtype=np.float64) if rows is None else np.asarray(rows, dtype=np.float64)
    n = len(t)
    if n < 2 or readout == 0:
        q = np.zeros((n, len(rows), 4))
        q[..., 0] = 1.0
        return q
    rate = r / np.diff(t)[:, None]  # (N-1, 3)
    w = np.empty((n, 3))
    w[0], w[-1] = rate[0], rate[-1]
    w[1:-1] = 0.5 * (rate[:-1] + rate[1:])
    dt_rows = row_times(0.0, height, readout, rows) - (height - 1) / 2.0 / height * readout  # (R,)
    return qexp(w[:, None, :] * dt_rows[None, :, None])


@dataclass(frozen=True)
class FlowPath:
    """The IMU-free paths of a clip: ``t (N,)`` mid-row times, ``rotvecs (N-1, 3)`` flow rotations,
    ``q_flow (N, 4)`` their integral (drifting, first frame = identity), ``q_virtual (N, 4)`` its
    smoothing."""

    t: np.ndarray
    rotvecs: np.ndarray
    q_flow: np.ndarray
    q_virtual: np.ndarray

    @property
    def corrections(self) -> np.ndarray:
        """``Δ_k = q_flow_k^-1 ⊗ v_k`` ``(N, 4)``: the virtual camera relative to the real one
        (drift-free)."""
        return relative_to_real(self.q_flow, self.q_virtual)

    def warp_inputs(self, height: int, readout: float, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(q_virtual, q_rows)`` for :func:`fwstab.warp.core.output_to_source` in each frame's own mid-row
        camera frame: ``Δ (N, 4)`` and the rows about the mid row ``(N, R, 4)``
        (:func:`flow_row_orientations`).
        """
        return self.corrections, flow_row_orientations(self.t, self.rotvecs, height, readout, rows)


def flow_path(t: np.ndarray, rotvecs: np.ndarray, smoother: Smoother, q0: np.ndarray | None = None) -> FlowPath:
    """Integrate ``rotvecs (N-1, 3)`` (between consecutive frames' mid rows) and smooth the result with
    ``smoother``."""
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    r = np.asarray(rotvecs, dtype=np.float64).reshape(-1, 3)
    if len(r) != len(t) - 1:
        raise ValueError(f"{len(t)} frame times need {len(t) - 1} rotations, got {len(r)}")
    q_flow = integrate_rotations(r, q0)
    return FlowPath(t, r, q_flow, smoother.smooth(t, q_flow))

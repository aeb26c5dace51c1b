"""A clock step put on the gyro's own discontinuity (:func:`sharpen_steps`).

The whole-flight sync places a step of the IMU clock from the flow (:func:`~fwstab.motion.clock_search.
locate_step`, then :func:`~fwstab.motion.clock_search.refine_step` to 0.25 ms). Where the flow is weak (sky, low
texture) that placement can be several milliseconds off, and for a step that leaves motion unmeasured (``size >
0``, a joined log that lost time) the samples between the placed and the true step are then put ``size`` away
from the motion they measured. The log itself shows where the step is: a sample measures the motion at
``t + offset`` on one side and ``t + offset + size`` on the other, so the angular rate jumps between two
samples (by the rate's change over ``size``: exactly the error a misplaced step makes, so the jump is large
where the placement matters). Near the placed step (``± half``) each boundary between two samples is scored by
how much better two quadratics (:data:`SIDE` samples each side, all three axes) fit the gyro than one across it;
the best boundary replaces the flow's placement when it beats the median boundary there by :data:`SHARP_RATIO`
(a decisive change point; motion that is merely fast, vibration or noise scores alike everywhere and leaves the
step where the flow put it).
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import replace

import numpy as np

from fwstab.imu.clock import ClockModel
from fwstab.imu.data import ImuData

log = logging.getLogger(__name__)

#: samples fitted on each side of a candidate boundary, and the local polynomials' degree
SIDE, DEGREE = 8, 2
#: the best boundary must fit this many times better (one polynomial's residual over two) than the median one
SHARP_RATIO = 10.0


def _residual(t: np.ndarray, y: np.ndarray, degree: int) -> float:
    V = np.vander(t, degree + 1)
    coef = np.linalg.lstsq(V, y, rcond=None)[0]
    return float(((y - V @ coef) ** 2).sum())


def change_point(
    imu: ImuData, tau: float, half: float, side: int = SIDE, degree: int = DEGREE
) -> tuple[float, float] | None:
    """``(t, ratio)``: the IMU time between the two samples where the gyro changes most abruptly within ``tau ±
    half`` (the middle of the boundary), and how many times better it splits the samples around it than the
    median boundary there; None where fewer than 3 boundaries with ``side`` samples on each side exist."""
    t, w = imu.t, imu.gyro
    ks = np.flatnonzero((t >= tau - half) & (t <= tau + half))
    ks = ks[(ks >= side) & (ks + side <= len(t))]
    if ks.size < 3:
        return None
    gains = np.empty(ks.size)
    for j, k in enumerate(ks):
        tl, tr = t[k - side : k] - t[k], t[k : k + side] - t[k]
        one = _residual(np.r_[tl, tr], w[k - side : k + side], degree)
        two = _residual(tl, w[k - side : k], degree) + _residual(tr, w[k : k + side], degree)
        gains[j] = one / max(two, 1e-300)
    j = int(np.argmax(gains))
    k = int(ks[j])
    return 0.5 * float(t[k - 1] + t[k]), float(gains[j] / max(float(np.median(gains)), 1e-300))


def sharpen_steps(imu: ImuData, model: ClockModel, steps: list, half: float, ratio: float = SHARP_RATIO):
    """``(model, steps)`` with each step (:class:`~fwstab.motion.clock_steps.ClockStep`) moved onto the gyro's
    change point within ``± half`` s (IMU clock) of where it is, where that one is decisive (``ratio``; module
    docstring); the steps' order kept (else the input is returned)."""
    if not steps:
        return model, steps
    moved = list(steps)
    for i, st in enumerate(steps):
        got = change_point(imu, float(st.t_imu), float(half))
        if got is None or got[1] < ratio:
            continue
        tau = got[0]
        off = float(model.offsets[i]) + model.drift * (tau - model.t_ref)  # the segment before the step
        moved[i] = replace(st, t_imu=tau, t_video=tau + off)
        log.debug(f"clock step moved {1e3 * (tau - st.t_imu):+.2f} ms onto the gyro's change point (x{got[1]:.0f})")
    taus = [s.t_imu for s in moved]
    if any(b <= a for a, b in itertools.pairwise(taus)):
        return model, steps
    return ClockModel(model.offsets, model.drift, tuple(taus), model.t_ref), moved

"""The flow's error scale (fwstab.motion.repair_solve.vision_scale): measured on the calibration pairs against the
gyro, it down-weights a flow that is worse than its sigmas say, everywhere in the repair."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from _shared import turn_error_deg
from fwstab.imu.data import ImuData
from fwstab.imu.faults import detect_faults
from fwstab.motion.repair import PairRotations, RepairConfig, repair_imu
from fwstab.motion.repair_solve import pair_rotations_of, vision_scale

P = 1 / 500.0
T = np.arange(0.0, 3.0, P)
MID = np.arange(0.02, 2.98, 1 / 60.0)


def _z(c: float, n: int, rng) -> np.ndarray:
    """Per pair ``|e| / sigma / sqrt(3)`` of errors ``c`` times the declared sigma on each axis."""
    return np.linalg.norm(rng.normal(0.0, c, (n, 3)), axis=1) / math.sqrt(3.0)


def test_vision_scale_is_the_rms_of_the_normalised_residuals_less_its_largest():
    rng = np.random.default_rng(0)
    assert abs(vision_scale(_z(3.0, 4000, rng), trim=0.0) - 3.0) < 0.1
    trimmed = vision_scale(_z(3.0, 4000, rng))
    assert 2.6 < trimmed < 3.0  # the 2 % largest left out
    assert abs(vision_scale(_z(1.0, 4000, rng), trim=0.0) - 1.0) < 0.04
    z = _z(0.7, 1000, rng)
    z[::100] = 300.0  # ten gross flow failures in a flow otherwise better than its sigmas
    assert vision_scale(z, trim=0.0) > 20.0 and vision_scale(z) < 1.0
    assert vision_scale(np.zeros(0)) == 1.0


def _turn_error_deg(imu: ImuData, rate: np.ndarray, t0: float, t1: float) -> float:
    return turn_error_deg(imu, T, rate, t0, t1)


def test_a_flow_worse_than_its_sigmas_weighs_less_across_a_dropout():
    """A 7 Hz wing beat (2 rad/s) with a 150 ms dropout; the frame rotations' errors are 4x the sigma they
    declare. The repair measures that on the fault-free pairs and leans on the beat the gyro shows around the gap:
    the gap's rotation comes back better than with the declared sigmas."""
    rng = np.random.default_rng(3)
    rate = np.stack(
        [2.0 * np.sin(2 * np.pi * 7 * T), 1.2 * np.sin(2 * np.pi * 7 * T + 1.0), 0.3 * np.sin(2 * np.pi * 0.5 * T)], 1
    )
    g = rate + rng.normal(0.0, 0.005, rate.shape)
    gap = (T >= 1.4) & (T < 1.55)
    imu = ImuData(T[~gap], g[~gap])
    sig = math.radians(0.05)
    f = pair_rotations_of(T, rate, MID[:-1], MID[1:]) + rng.normal(0.0, 4 * sig, (len(MID) - 1, 3))
    pairs = PairRotations(np.arange(len(MID) - 1), MID[:-1], MID[1:], f, np.full(len(f), sig))
    faults = detect_faults(imu.t, imu.gyro)
    fixed, rep = repair_imu(imu, pairs, faults, frame_t=MID)
    plain, rep0 = repair_imu(imu, pairs, faults, frame_t=MID, config=replace(RepairConfig(), scale_vision=False))
    assert 3.3 < rep.vision_scale < 4.3 and rep0.vision_scale == 1.0
    assert "less accurate than their fit says" in rep.summary() and "less accurate" not in rep0.summary()
    err, err0 = _turn_error_deg(fixed, rate, 1.38, 1.57), _turn_error_deg(plain, rate, 1.38, 1.57)
    assert err < 0.7 * err0

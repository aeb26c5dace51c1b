"""The wing beat as the repair's prior mean over clipped samples (fwstab.motion.repair,
``RepairConfig.wingbeat_saturation``): a constructed flight whose drifting 7 Hz beat clips at each peak, and a
clipped slow swing (no beat: the repair as without it)."""

from __future__ import annotations

import numpy as np

from fwstab.imu.data import ImuData
from fwstab.imu.faults import detect_faults
from fwstab.motion.repair import RepairConfig, repair_imu
from fwstab.motion.repair_wingbeat import clipped_clusters
from motion.test_repair import MID, T, _pairs
from motion.test_repair_wingbeat import _beat

OFF = RepairConfig(calibrate=False, wingbeat_saturation=False)
ON = RepairConfig(calibrate=False, wingbeat_saturation=True)


def _clipped_error(cfg: RepairConfig, rate: np.ndarray, fs: float, seed: int, sigma_deg: float):
    """RMS error (rad/s) of the repaired clipped x samples inside the video, and the repaired log."""
    rng = np.random.default_rng(seed)
    g = rate + rng.normal(0.0, 0.005, rate.shape)
    g[:, 0] = np.clip(g[:, 0], -fs, fs)
    imu = ImuData(T, g)
    faults = detect_faults(imu.t, imu.gyro)
    sat = faults.saturation_mask()[:, 0] & (T > MID[0] + 0.05) & (T < MID[-1] - 0.05)
    fixed, _ = repair_imu(imu, _pairs(rate, sigma_deg, rng), faults, frame_t=MID, config=cfg)
    np.testing.assert_array_equal(fixed.gyro[~faults.saturation_mask()], imu.gyro[~faults.saturation_mask()])
    return float(np.sqrt(np.mean((fixed.gyro[sat, 0] - rate[sat, 0]) ** 2))), fixed


def test_clipped_beat_declipped_by_the_beat():
    """The beat's x axis (2.5 rad/s, harmonics 0.35 and 0.15, peaks up to 3.27) clipped at ±2.6 rad/s, frame
    rotations of 0.5 deg noise: the clipped samples' RMS error, four draws, 0.036-0.039 rad/s with the smoothness
    prior (which flattens each peak) and 0.025-0.027 with the beat fitted on the unclipped gyro around them
    (measured)."""
    rate = _beat()
    off = [_clipped_error(OFF, rate, 2.6, s, 0.5)[0] for s in range(4)]
    on = [_clipped_error(ON, rate, 2.6, s, 0.5)[0] for s in range(4)]
    assert min(off) > 0.034
    assert max(on) < 0.029


def test_clipped_swing_without_a_beat_no_change():
    """A 0.5 Hz swing of 4 rad/s clipped at 3.5: the fit completes under 4 periods over its context, so no beat
    is used and the repair is bit for bit the one without."""
    rate = np.stack([4.0 * np.sin(2 * np.pi * 0.5 * T), 0.3 * np.cos(2 * np.pi * 0.3 * T), np.full(T.size, 0.1)], 1)
    _, a = _clipped_error(OFF, rate, 3.5, 1, 0.1)
    _, b = _clipped_error(ON, rate, 3.5, 1, 0.1)
    np.testing.assert_array_equal(a.gyro, b.gyro)


def test_clipped_rows_clustered():
    """Clipped rows in clusters of at most 0.5 s: 11 peaks at 7 Hz over 1.5 s make three fits, not eleven."""
    t = np.arange(0.0, 1.5, 0.002)
    clipped = np.sin(2 * np.pi * 7 * t) > 0.95
    out = clipped_clusters(t, clipped)
    assert len(out) == 3
    assert sum(r.sum() for _, r in out) == clipped.sum()
    assert all(t1 - t0 <= 0.5 for (t0, t1), _ in out)

"""The wing beat as the repair's prior mean over a dropout (fwstab.motion.repair, ``RepairConfig.wingbeat_gaps``):
a constructed flight whose drifting 7 Hz beat goes on through a 150 ms dropout, bridged with weak and with good
frame rotations, and logs with no beat (no fit: the repair as without it)."""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import butter, sosfiltfilt

from fwstab.imu.data import ImuData
from fwstab.imu.faults import detect_faults
from fwstab.motion.repair import PairRotations, RepairConfig, repair_imu
from fwstab.motion.repair_solve import pair_rotations_of
from fwstab.motion.repair_wingbeat import fit_wingbeat
from motion.test_repair import MID, T, _pairs, _turn_error_deg
from motion.test_repair_wingbeat import _beat

GAP = (T >= 1.2) & (T < 1.35)
OFF = RepairConfig(calibrate=False, wingbeat_gaps=False)  # vision taken as measured (no fault-free pairs)
ON = RepairConfig(calibrate=False, wingbeat_gaps=True, gap_beat_cv=False)  # the beat at its configured scale


def _flight(seed: int, sigma_deg: float, turn_deg: float = 0.0, rate: np.ndarray | None = None):
    """The beat (or ``rate``) with a raised-cosine yaw turn of ``turn_deg`` inside the dropout, gyro noise 0.005
    rad/s, frame rotations at 60 fps with ``sigma_deg`` of noise; the log without the dropout's 75 samples."""
    rng = np.random.default_rng(seed)
    rate = _beat() if rate is None else rate.copy()
    x = (T[GAP] - 1.2) / 0.15
    rate[GAP, 1] += math.radians(turn_deg) / 0.15 * (1 - np.cos(2 * np.pi * x))
    g = rate + rng.normal(0.0, 0.005, rate.shape)
    return ImuData(T[~GAP], g[~GAP]), rate, _pairs(rate, sigma_deg, rng)


def _bridged_error(cfg: RepairConfig, seed: int, sigma_deg: float, turn_deg: float = 0.0, rate=None) -> float:
    imu, rate, pairs = _flight(seed, sigma_deg, turn_deg, rate)
    faults = detect_faults(imu.t, imu.gyro)
    assert len(faults.dropouts) == 1 and faults.dropouts[0].samples == 75
    fixed, rep = repair_imu(imu, pairs, faults, frame_t=MID, config=cfg)
    np.testing.assert_array_equal(fixed.gyro[rep.source_index >= 0], imu.gyro)  # the logged samples untouched
    return _turn_error_deg(fixed, rate, 1.15, 1.40)


def test_weak_flow_over_a_dropout_bridged_with_the_beat():
    """Frame rotations of 2 deg noise (a sky with little texture): the bridged rotation's worst error over the
    dropout's frames, mean of six draws, 5.54 deg with the smoothness prior alone, 2.65 with the beat fitted on
    the clean gyro each side as its mean (measured; 1.9-10.3 and 1.2-4.5 per draw)."""
    off = [_bridged_error(OFF, s, 2.0) for s in range(6)]
    on = [_bridged_error(ON, s, 2.0) for s in range(6)]
    assert np.mean(off) > 5.0
    assert np.mean(on) < 3.0
    assert np.mean(on) < 0.6 * np.mean(off)


def test_a_turn_inside_the_dropout_still_follows_a_good_flow():
    """A 10 deg yaw turn hidden in the dropout on top of the beat, frame rotations of 0.03 deg noise: the beat
    (which knows nothing of the turn) leaves the bridge within 0.3 deg (0.07-0.21 over six draws, measured; the
    smoothness prior alone the same within 0.01)."""
    on = np.array([_bridged_error(ON, s, 0.03, turn_deg=10.0) for s in range(6)])
    off = np.array([_bridged_error(OFF, s, 0.03, turn_deg=10.0) for s in range(6)])
    assert on.max() < 0.3
    assert np.abs(on - off).max() < 0.02


def test_no_beat_no_change():
    """Motion without a beat: slow turns (a 0.5 Hz swing) and turbulence (white noise low-passed at 3 Hz, 1
    rad/s RMS). The fit explains them well (a slow "beat" of 1.2-1.7 Hz, 96-100 % of the variance) but completes
    under 4 periods over its 1.15 s context, so no beat is used and the repair is bit for bit the one without."""
    rng = np.random.default_rng(7)
    slow = 0.3 * np.sin(2 * np.pi * 0.5 * T)[:, None] * [1.0, -0.5, 0.7]
    turb = 3.0 * sosfiltfilt(butter(2, 3.0, fs=500, output="sos"), rng.normal(0.0, 1.0, (T.size, 3)), axis=0)
    for rate in (slow, turb):
        g = rate + rng.normal(0.0, 0.005, rate.shape)
        loose = fit_wingbeat(T, g, ~GAP, np.full(T.size, 0.005), (1.2, 1.35), 0.005, inside=False, min_explained=0)
        assert loose is not None and loose.explained > 0.9 and loose.f0 * 1.15 < 4.0
        imu, rate, pairs = _flight(3, 0.5, rate=rate)
        faults = detect_faults(imu.t, imu.gyro)
        a, _ = repair_imu(imu, pairs, faults, frame_t=MID, config=OFF)
        b, _ = repair_imu(imu, pairs, faults, frame_t=MID, config=ON)
        np.testing.assert_array_equal(a.gyro, b.gyro)


def test_a_gap_without_a_beat_keeps_its_own_prior_inside_another_gaps_context():
    """Two dropouts 0.3 s apart in the beat: the first takes the beat (no flow across it), the second has a good
    flow across it (0.01 deg) and, with ``wingbeat_gap_min_sigma_deg``, takes none, although it lies inside the
    first one's 0.5 s context. Its bridge is the smoothness prior's, bit for bit the repair without any beat: the
    first gap's beat reaches only the rows nearer to it than to any other gap or burst."""
    rng = np.random.default_rng(5)
    rate = _beat()
    a_gap, b_gap = (T >= 0.9) & (T < 1.0), (T >= 1.3) & (T < 1.4)
    keep = ~(a_gap | b_gap)
    imu = ImuData(T[keep], (rate + rng.normal(0.0, 0.005, rate.shape))[keep])
    pairs = _pairs(rate, 0.5, rng)
    k0, k1 = int(np.searchsorted(MID, 1.3)) - 1, int(np.searchsorted(MID, 1.4))
    across = pair_rotations_of(T, rate, MID[[k0]], MID[[k1]])
    pairs = PairRotations(
        np.r_[pairs.frame, k0],
        np.r_[pairs.s_a, MID[k0]],
        np.r_[pairs.s_b, MID[k1]],
        np.vstack([pairs.rotvec, across]),
        np.r_[pairs.sigma, math.radians(0.01)],
    )
    faults = detect_faults(imu.t, imu.gyro)
    assert len(faults.dropouts) == 2
    gated = RepairConfig(calibrate=False, wingbeat_gaps=True, wingbeat_gap_min_sigma_deg=0.05)
    off, rep = repair_imu(imu, pairs, faults, frame_t=MID, config=OFF)
    on, _ = repair_imu(imu, pairs, faults, frame_t=MID, config=gated)
    inserted = rep.source_index < 0
    first, second = inserted & (off.t < 1.15), inserted & (off.t > 1.15)
    assert first.sum() == 50 and second.sum() == 50
    np.testing.assert_array_equal(on.gyro[second], off.gyro[second])
    assert np.abs(on.gyro[first] - off.gyro[first]).max() > 0.05  # the first gap does take its beat

"""The gap beat's weight against the flow chosen on held-out gyro (fwstab.motion.repair_gapcv): constructed flights
through a 150 ms dropout whose frame rotations are worse than they declare (re-rendered footage), as good as they
declare, weak and declared so; a turn hidden in the gap that only the flow sees; and no stretch to test."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from fwstab.imu.faults import detect_faults
from fwstab.motion.repair import PairRotations, RepairConfig, repair_imu
from motion.test_repair import _turn_error_deg
from motion.test_repair_gapbeat import MID, T, _flight

BASE = RepairConfig(calibrate=False)  # vision taken as declared (no vision scale: the choice alone is tested)
SEEDS = range(6)


def _bridge(cfg: RepairConfig, seed: int, noise_deg: float, declared_deg: float, turn_deg=0.0, rate=None):
    """The bridged rotation's worst error over the dropout's frames (deg) and the report, for frame rotations of
    ``noise_deg`` white noise declared with ``declared_deg``."""
    imu, truth, pairs = _flight(seed, noise_deg, turn_deg, rate)
    pairs = PairRotations(
        pairs.frame, pairs.s_a, pairs.s_b, pairs.rotvec, np.full(len(pairs.sigma), math.radians(declared_deg))
    )
    fixed, rep = repair_imu(imu, pairs, detect_faults(imu.t, imu.gyro), frame_t=MID, config=cfg)
    np.testing.assert_array_equal(fixed.gyro[rep.source_index >= 0], imu.gyro)  # the logged samples untouched
    return _turn_error_deg(fixed, truth, 1.15, 1.40), rep


def _fixed(q: float) -> RepairConfig:
    return replace(BASE, gap_beat_cv=False, wingbeat_gap_prior_scale=q)


def test_a_flow_worse_than_it_declares_hands_the_gap_to_the_beat():
    """Frame rotations of 1.5 deg noise declaring 0.15 (ten times too sure, as on re-rendered footage): the held-out
    stretches choose the stiffest beat (x 0.25), and the worst error over the gap's frames, mean of six draws,
    falls from 5.20 deg at the configured x 4 to 1.93 (measured: 2.63-8.96 and 0.43-3.20 per draw)."""
    cv = [_bridge(BASE, s, 1.5, 0.15) for s in SEEDS]
    configured = [_bridge(_fixed(4.0), s, 1.5, 0.15)[0] for s in SEEDS]
    assert all(rep.gap_beat_scale == 0.25 for _, rep in cv)
    assert np.mean([e for e, _ in cv]) < 2.5
    assert np.mean(configured) > 4.5
    assert "chosen on held-out gyro" in cv[0][1].summary()


def test_the_choice_is_near_the_best_fixed_scale_whatever_the_flow():
    """Three flows: worse than declared (1.5 deg, declaring 0.15), weak and declared so (2 deg), good (0.03): the
    chosen scale's mean error is within 10 % (+0.02 deg) of the best of the fixed scales x 16, 4, 1, 0.25 on the
    same draws (measured: 1.93 against 1.93, 0.24 against 0.24, 0.12 against 0.10-0.12)."""
    for noise, declared in ((1.5, 0.15), (2.0, 2.0), (0.03, 0.03)):
        cv = np.mean([_bridge(BASE, s, noise, declared)[0] for s in SEEDS])
        best = min(np.mean([_bridge(_fixed(q), s, noise, declared)[0] for s in SEEDS]) for q in (16.0, 4.0, 1.0, 0.25))
        assert cv <= 1.1 * best + 0.02, (noise, declared, cv, best)


def test_a_turn_only_the_flow_sees_bridges_at_the_configured_scale():
    """A pure periodic beat (the held-out stretches choose the stiffest beat, x 0.25) with a 20 deg yaw turn hidden in
    the dropout and a good flow (0.05 deg): the gap's own flow rows depart from the stiff bridge far beyond the
    stretches' residuals, so that window is solved again at the configured scale: within 0.4 deg (0.14-0.33
    measured), against 6.1-6.6 deg without the check, and the same as without the choice."""
    s = 2 * np.pi * T
    beat = 5 * np.stack([0.3 * np.sin(6 * s), 0.09 * np.sin(6 * s + 0.5) + 0.2, 0.15 * np.sin(12 * s + 2.0)], 1)
    for seed in range(3):
        e, rep = _bridge(BASE, seed, 0.05, 0.05, 20.0, beat)
        blind, _ = _bridge(replace(BASE, gap_beat_cv_departure=math.inf), seed, 0.05, 0.05, 20.0, beat)
        off, _ = _bridge(replace(BASE, gap_beat_cv=False), seed, 0.05, 0.05, 20.0, beat)
        assert rep.gap_beat_scale == 0.25 and rep.gap_beat_departed == 1
        assert e < 0.4 and blind > 5.0
        assert e == off


def test_no_stretch_to_hold_out_keeps_the_configured_scale_bit_for_bit():
    """Held-out stretches 10 s away from the gap lie outside the log: nothing is tested, the configured scale
    stands and the repair is bit for bit the one without the choice."""
    far = replace(BASE, gap_beat_cv_sep_s=10.0)
    imu, _, pairs = _flight(2, 1.5, 0.0)
    faults = detect_faults(imu.t, imu.gyro)
    a, rep = repair_imu(imu, pairs, faults, frame_t=MID, config=far)
    b, _ = repair_imu(imu, pairs, faults, frame_t=MID, config=replace(BASE, gap_beat_cv=False))
    assert rep.gap_beat_scale is None and rep.gap_beat_departed == 0
    np.testing.assert_array_equal(a.gyro, b.gyro)


def test_the_held_out_stretches_of_a_clip_are_capped(monkeypatch):
    """A log with many gaps costs a bounded number of bridges: the one gap here has a stretch each side (both
    bridged by default), and ``gap_beat_cv_max_stretches=1`` bridges one of them."""
    import fwstab.motion.repair_gapcv as gapcv

    seen: list[tuple[float, float]] = []
    real = gapcv._bridge_errors

    def spy(x, p0, p1, scales, cfg):
        seen.append((p0, p1))
        return real(x, p0, p1, scales, cfg)

    monkeypatch.setattr(gapcv, "_bridge_errors", spy)
    for cap, expected in ((16, 2), (1, 1)):
        seen.clear()
        _, rep = _bridge(replace(BASE, gap_beat_cv_max_stretches=cap), 0, 1.5, 0.15)
        assert len(seen) == expected
        assert rep.gap_beat_scale == 0.25

"""Bridging a gap from vision (fwstab.motion.repair): the prior loosened over a gap's inserted samples lets a
sharp turn hidden in a dropout follow the frame rotations, and the pairs over gaps and bursts are measured by
their own (finer) flow, when one is given, while the rest keep the working width; one flow from the frame before
each gap to the frame after it (fwstab.motion.repair_vision) keeps the pairs' errors from adding up."""

from __future__ import annotations

import math

import numpy as np

from fwstab.data.source import load_source
from fwstab.geometry.rolling_shutter import mid_row_time
from fwstab.geometry.rotations import qconj, qlog, qmul
from fwstab.imu.data import ImuData
from fwstab.imu.faults import detect_faults
from fwstab.motion.repair import PairRotations, RepairConfig, repair_imu
from fwstab.motion.repair_solve import pair_rotations_of
from fwstab.motion.repair_source import pairs_needed, repair_source
from fwstab.motion.repair_vision import measure_spanning_rotations, spanning_pairs, stack_pairs
from fwstab.synth.faults import DropoutConfig, FaultsConfig, SaturationConfig, read_fault_truth
from fwstab.synth.generate import ClipSpec, VideoConfig
from motion.test_repair import MID, T, _pairs, _turn_error_deg

SMALL = VideoConfig(width=320, height=180, fps=60.0, duration_s=2.0)
FAULTY = FaultsConfig(
    family="test",
    saturation=SaturationConfig(clipped_fraction=(0.05, 0.05)),
    dropouts=DropoutConfig(count=2, length_ms=(120.0, 150.0)),
)


def on_true_clock(d):
    """A faulted synthetic clip's source with its IMU on the true clock, and its frames' mid-row times."""
    truth = read_fault_truth(d)
    assert truth is not None
    src = load_source(d, time_offset=float(truth.time_map.offset))
    return src, mid_row_time(np.asarray(src.t_start, float), src.camera.height, float(src.readout))


def _turn_in_gap(seed: int) -> tuple[ImuData, np.ndarray, PairRotations]:
    """A 20 degree yaw turn (raised cosine) entirely inside a 150 ms dropout, over a slow 6 / 12 Hz wing beat
    (0.3 rad/s), the log's noise 0.005 rad/s, frame rotations at 60 fps with 0.1 deg of noise."""
    rng = np.random.default_rng(seed)
    s = 2 * np.pi * T
    rate = np.stack([0.3 * np.sin(6 * s), 0.09 * np.sin(6 * s + 0.5) + 0.2, 0.15 * np.sin(12 * s + 2.0)], 1)
    gap = (T >= 1.2) & (T < 1.35)
    x = (T[gap] - 1.2) / 0.15
    rate[gap, 1] += math.radians(20.0) / 0.15 * (1 - np.cos(2 * np.pi * x))
    g = rate + rng.normal(0.0, 0.005, rate.shape)
    return ImuData(T[~gap], g[~gap]), rate, _pairs(rate, 0.1, rng)


def test_loose_gap_prior_follows_a_sharp_turn():
    """Six draws of the turn: with the prior as stiff inside the gap as the log's steady motion sets it
    (``gap_prior_scale=1``) the bridged turn is 0.85 deg off on average (measured); loosened (the default) 0.59."""
    stiff, loose = [], []
    for seed in range(6):
        imu, rate, pairs = _turn_in_gap(seed)
        faults = detect_faults(imu.t, imu.gyro)
        for cfg, out in ((RepairConfig(gap_prior_scale=1.0), stiff), (RepairConfig(), loose)):
            fixed, rep = repair_imu(imu, pairs, faults, frame_t=MID, config=cfg)
            assert len(rep.spans) == 1 and rep.spans[0].kinds == ("dropout",)
            np.testing.assert_array_equal(fixed.gyro[rep.source_index >= 0], imu.gyro)
            out.append(_turn_error_deg(fixed, rate, 1.15, 1.40))
    assert RepairConfig().gap_prior_scale > 1.0
    assert np.mean(stiff) > 0.8
    assert np.mean(loose) < 0.68
    assert np.mean(loose) < np.mean(stiff) - 0.15


def test_gap_pairs_are_measured_by_the_detail_flow(synthetic_clip):
    """Two dropouts and 5 % clipping: the pairs over and around the dropouts (not the clipped spans) go to
    ``measure_detail``, every other needed pair to ``measure`` at the working width, no pair to both, and the
    solve sees the detail measurement there (stand-ins from the true path: no frame decoded)."""
    d = synthetic_clip(ClipSpec("architecture", 5, SMALL, faults=FAULTY))
    src, frame_t = on_true_clock(d)
    true = src.clip.gt().true_track()
    asked: dict[str, np.ndarray] = {}

    def stand_in(name: str, sigma_deg: float):
        def measure(s, pairs, progress=None):
            k = np.asarray(pairs, dtype=np.int64)
            asked[name] = k
            qa, qb = true.at(frame_t[k], extrapolate=True), true.at(frame_t[k + 1], extrapolate=True)
            rv = qlog(qmul(qconj(qa), qb))
            return PairRotations(k, frame_t[k], frame_t[k + 1], rv, np.full(k.size, math.radians(sigma_deg)))

        return measure

    fixed, rep = repair_source(
        src, measure=stand_in("working", 0.2), measure_detail=stand_in("detail", 0.02), measure_spanning=None
    )
    assert fixed is not src and not rep.unrepaired
    gaps = [(s.t0, s.t1) for s in rep.spans if "dropout" in s.kinds]
    assert len(gaps) == 2 and len(rep.spans) > 2
    want = pairs_needed(frame_t, gaps, RepairConfig().margin_s, 0)
    np.testing.assert_array_equal(asked["detail"], want)
    assert 0 < want.size < 40 and not np.isin(asked["working"], want).any()
    assert asked["working"].size + want.size == len(frame_t) - 1  # 2 s at 60 fps: the spread covers every pair
    sig = {s.t0: s.sigma_deg for s in rep.spans if "dropout" in s.kinds}
    assert max(sig.values()) < 0.1  # the gaps rest on the 0.02 deg detail pairs, not the 0.2 deg ones
    asked.clear()
    _, rep2 = repair_source(src, measure=stand_in("working", 0.2), measure_spanning=None)  # default: no detail
    assert "detail" not in asked and asked["working"].size == len(frame_t) - 1
    assert min(s.sigma_deg for s in rep2.spans if "dropout" in s.kinds) > max(sig.values())


def test_a_flow_across_the_gap_stops_the_pairs_errors_adding_up():
    """The 20 degree turn in a 150 ms dropout, its ten frame pairs each 0.06 deg off the same way (a moving
    object, parallax: errors that do not average out) besides 0.02 deg of noise: bridged from the pairs alone
    the turn is off by their sum; with one flow from the frame before the gap to the frame after it (as far
    off as one pair) the error drops to a fifth (measured: 0.36 -> 0.07 deg)."""
    rng = np.random.default_rng(7)
    imu, rate, _ = _turn_in_gap(7)
    bias = np.radians([0.0, 0.06, 0.0])
    sig = math.radians(0.06)
    k = np.arange(len(MID) - 1)
    f = pair_rotations_of(T, rate, MID[:-1], MID[1:]) + rng.normal(0.0, math.radians(0.02), (k.size, 3))
    over = (MID[1:] > 1.2) & (MID[:-1] < 1.35)
    f[over] += bias
    pairs = PairRotations(k, MID[:-1], MID[1:], f, np.full(k.size, sig))
    ab = spanning_pairs(MID, [(1.2, 1.35)])
    assert ab.tolist() == [[int(np.searchsorted(MID, 1.2)) - 1, int(np.searchsorted(MID, 1.35))]]
    sa, sb = MID[ab[:, 0]], MID[ab[:, 1]]
    across = PairRotations(ab[:, 0], sa, sb, pair_rotations_of(T, rate, sa, sb) + bias, np.full(1, sig))
    faults = detect_faults(imu.t, imu.gyro)
    plain, _ = repair_imu(imu, pairs, faults, frame_t=MID)
    both, rep = repair_imu(imu, stack_pairs(pairs, across), faults, frame_t=MID)
    e_plain, e_both = _turn_error_deg(plain, rate, 1.15, 1.40), _turn_error_deg(both, rate, 1.15, 1.40)
    assert e_plain > 0.3
    assert e_both < 0.12
    assert rep.spans[0].pairs == int(over.sum()) + 1 and rep.spans[0].repaired


def test_each_gap_is_spanned_by_one_measured_flow(synthetic_clip):
    """The clip's two dropouts: repair_source asks ``measure_spanning`` for one pair of frames across each
    (the frame before, the frame after: 9 and 10 frames apart), and the default measurement's rotations between
    them match the true path's to 7 % (measured: 0.31 and 0.24 deg of 6.0 and 5.7: the flow's scale error, which
    the calibration takes out, as large as over the chained pairs)."""
    d = synthetic_clip(ClipSpec("architecture", 5, SMALL, faults=FAULTY))
    src, frame_t = on_true_clock(d)
    got: dict[str, PairRotations] = {}

    def spanning(s, ab, progress=None):
        got["pairs"] = out = measure_spanning_rotations(s, ab, progress)
        return out

    _, rep = repair_source(src, measure_spanning=spanning, anchored=False)
    gaps = [(s.t0, s.t1) for s in rep.spans if "dropout" in s.kinds]
    ab = spanning_pairs(frame_t, gaps)
    p = got["pairs"]
    assert ab.shape == (2, 2) and (ab[:, 1] - ab[:, 0] >= 8).all()
    np.testing.assert_array_equal(p.frame, ab[:, 0])
    assert p.valid.all() and (p.s_a < [g[0] for g in gaps]).all() and (p.s_b > [g[1] for g in gaps]).all()
    true = src.clip.gt().true_track()
    rv = qlog(qmul(qconj(true.at(p.s_a)), true.at(p.s_b)))
    err = np.degrees(np.linalg.norm(p.rotvec - rv, axis=1))
    assert err.max() < 0.4 and (err < 0.07 * np.degrees(np.linalg.norm(rv, axis=1))).all()
    assert not rep.unrepaired


def test_spanning_pairs_cut_a_long_span_into_even_pieces():
    """A 0.6 s burst at 60 fps (37 frames between the frames around it): four pieces of 9-10 frames that chain
    from the frame before it to the frame after it (three of 12-13 at a reach of 15); a span inside one frame
    interval gets none."""
    t = np.arange(120) / 60.0
    ab = spanning_pairs(t, [(1.005, 1.605)])
    assert ab[0, 0] == 60 and ab[-1, 1] == 97 and (ab[1:, 0] == ab[:-1, 1]).all()
    assert len(ab) == 4 and set(np.diff(ab, axis=1).ravel().tolist()) <= {9, 10}
    ab15 = spanning_pairs(t, [(1.005, 1.605)], max_frames=15)
    assert len(ab15) == 3 and set(np.diff(ab15, axis=1).ravel().tolist()) <= {12, 13}
    assert spanning_pairs(t, [(1.001, 1.01)]).shape == (0, 2)

"""Anchored flows over a gap (fwstab.motion.repair_vision.anchored_pairs): besides the flow across the gap, the
flow from the frame before it to every frame inside and from every frame inside to the frame after it, so each
frame's orientation in the gap rests on one pair's error, not on the sum of the consecutive pairs' errors."""

from __future__ import annotations

import math

import numpy as np

from fwstab.geometry.rotations import qangle, qconj, qlog, qmul
from fwstab.imu.data import ImuData
from fwstab.imu.faults import detect_faults
from fwstab.imu.integrate import OrientationTrack, integrate_gyro
from fwstab.motion.repair import PairRotations, repair_imu
from fwstab.motion.repair_solve import pair_rotations_of
from fwstab.motion.repair_source import repair_source
from fwstab.motion.repair_vision import anchored_pairs, spanning_pairs, stack_pairs, within_reach
from fwstab.synth.faults import DropoutConfig, FaultsConfig
from fwstab.synth.generate import ClipSpec, VideoConfig
from motion.test_repair_bridge import on_true_clock

P = 1 / 500.0
T = np.arange(0.0, 3.0, P)
MID = np.arange(0.02, 2.98, 1 / 60.0)  # frame mid-row times
GAP = (1.2, 1.35)
SMALL = VideoConfig(width=320, height=180, fps=60.0, duration_s=2.0)
DROPS = FaultsConfig(family="test", dropouts=DropoutConfig(count=2, length_ms=(120.0, 150.0)))


def test_anchored_pairs_pin_every_frame_of_a_piece_from_both_ends():
    """A 0.6 s burst (37 frames between its anchors, four pieces of 9-10): each piece's two anchors, the flow
    from the first to every frame inside and from every frame inside to the last; no one-frame pair."""
    t = np.arange(120) / 60.0
    span = [(1.005, 1.605)]
    ab = anchored_pairs(t, span)
    pieces = spanning_pairs(t, span)
    assert {tuple(r) for r in pieces.tolist()} <= {tuple(r) for r in ab.tolist()}
    assert (np.diff(ab, axis=1) >= 2).all() and (np.diff(ab, axis=1) <= 10).all()
    for a, b in pieces.tolist():
        inner = range(a + 1, b)
        assert all([a, k] in ab.tolist() for k in inner if k - a >= 2)
        assert all([k, b] in ab.tolist() for k in inner if b - k >= 2)
    assert len(ab) == sum(2 * (b - a - 2) + 1 for a, b in pieces.tolist())
    assert anchored_pairs(t, [(1.001, 1.01)]).shape == (0, 2)
    assert len(anchored_pairs(t, span, max_frames=8)) < len(ab)


def _turn_in_gap():
    """A 20 degree yaw turn (raised cosine) inside a 150 ms dropout over a slow wing beat; log noise 0.005
    rad/s."""
    rng = np.random.default_rng(11)
    s = 2 * np.pi * T
    rate = np.stack([0.3 * np.sin(6 * s), 0.09 * np.sin(6 * s + 0.5) + 0.2, 0.15 * np.sin(12 * s + 2.0)], 1)
    gap = (T >= GAP[0]) & (T < GAP[1])
    x = (T[gap] - GAP[0]) / 0.15
    rate[gap, 1] += math.radians(20.0) / 0.15 * (1 - np.cos(2 * np.pi * x))
    g = rate + rng.normal(0.0, 0.005, rate.shape)
    return ImuData(T[~gap], g[~gap]), rate, rng


def _mid_gap_error_deg(imu: ImuData, rate: np.ndarray) -> float:
    """Largest angle, over the frames inside the gap, between the rotation from the frame before it and the
    truth's."""
    a = int(np.searchsorted(MID, GAP[0])) - 1
    b = int(np.searchsorted(MID, GAP[1]))
    s = MID[a : b + 1]
    est = OrientationTrack(imu.t, integrate_gyro(imu.t, imu.gyro)).at(s)
    tru = OrientationTrack(T, integrate_gyro(T, rate)).at(s)
    rel = qmul(qconj(qmul(qconj(est[:1]), est)), qmul(qconj(tru[:1]), tru))
    return math.degrees(float(qangle(rel).max()))


def test_anchored_flows_beat_the_chained_and_spanning_ones_inside_a_gap():
    """The turn in a 150 ms dropout; the consecutive pairs over it drift 0.06 deg the same way over its first
    half and back over its second (a moving object crossing the view: errors that do not average out, and cancel
    at the ends, so the flow across the gap cannot see them); every longer flow is as far off as one pair (0.06
    deg, in its own direction). Bridged from the consecutive pairs and the flow across the gap, the middle of the
    gap is off by the half's sum (measured 0.36 deg); with the anchored flows as well, 0.13."""
    imu, rate, rng = _turn_in_gap()
    sig = math.radians(0.1)
    k = np.arange(len(MID) - 1)
    f = pair_rotations_of(T, rate, MID[:-1], MID[1:]) + rng.normal(0.0, math.radians(0.02), (k.size, 3))
    over = np.flatnonzero((MID[1:] > GAP[0]) & (MID[:-1] < GAP[1]))
    half = over.size // 2
    f[over[:half], 1] += sig
    f[over[half : 2 * half], 1] -= sig
    pairs = PairRotations(k, MID[:-1], MID[1:], f, np.full(k.size, sig))

    def flows(ab: np.ndarray) -> PairRotations:
        sa, sb = MID[ab[:, 0]], MID[ab[:, 1]]
        err = rng.normal(0.0, 1.0, (len(ab), 3))
        err *= sig / np.linalg.norm(err, axis=1, keepdims=True)
        return PairRotations(ab[:, 0], sa, sb, pair_rotations_of(T, rate, sa, sb) + err, np.full(len(ab), sig))

    faults = detect_faults(imu.t, imu.gyro)
    span_ab, anch_ab = spanning_pairs(MID, [GAP]), anchored_pairs(MID, [GAP])
    assert len(span_ab) == 1 and len(anch_ab) > 10
    spanned, _ = repair_imu(imu, stack_pairs(pairs, flows(span_ab)), faults, frame_t=MID)
    anchored, rep = repair_imu(imu, stack_pairs(pairs, flows(anch_ab)), faults, frame_t=MID)
    e_span, e_anch = _mid_gap_error_deg(spanned, rate), _mid_gap_error_deg(anchored, rate)
    assert e_span > 0.3
    assert e_anch < 0.2
    assert rep.spans[0].repaired and rep.spans[0].pairs == over.size + len(anch_ab)
    np.testing.assert_array_equal(anchored.gyro[rep.source_index >= 0], imu.gyro)


def test_repair_source_asks_for_the_anchored_flows_and_they_enter_the_solve(synthetic_clip):
    """Two dropouts: by default repair_source asks ``measure_spanning`` for
    :func:`anchored_pairs` of the gaps (``anchored=False``: the pieces across them only), and every one of those
    rows is counted over its gap; they change the estimate (the more, the more they weigh: ``anchor_sigma_scale``)
    but not the gap's posterior sigma (stand-ins from the true path: no frame decoded)."""
    d = synthetic_clip(ClipSpec("architecture", 5, SMALL, faults=DROPS))
    src, frame_t = on_true_clock(d)
    true = src.clip.gt().true_track()
    asked: list[np.ndarray] = []

    def measure(s, pairs, progress=None):
        k = np.asarray(pairs, dtype=np.int64)
        return spanning(s, np.stack([k, k + 1], 1))

    def spanning(s, ab, progress=None):
        ab = np.asarray(ab, dtype=np.int64).reshape(-1, 2)
        if not (np.diff(ab, axis=1) == 1).all():
            asked.append(ab)
        sa, sb = frame_t[ab[:, 0]], frame_t[ab[:, 1]]
        rv = qlog(qmul(qconj(true.at(sa, extrapolate=True)), true.at(sb, extrapolate=True)))
        return PairRotations(ab[:, 0], sa, sb, rv, np.full(len(ab), math.radians(0.05)))

    _, plain = repair_source(src, measure=measure, measure_spanning=spanning, anchored=False)
    gaps = [(s.t0, s.t1) for s in plain.spans if "dropout" in s.kinds]
    assert len(gaps) == 2
    np.testing.assert_array_equal(asked[-1], spanning_pairs(frame_t, gaps))
    fixed, rep = repair_source(src, measure=measure, measure_spanning=spanning)
    want = anchored_pairs(frame_t, gaps)
    np.testing.assert_array_equal(asked[-1], want)
    assert len(want) >= 2 * 7 + 2 and fixed is not src and not rep.unrepaired
    extra = sum(r.pairs for r in rep.spans if "dropout" in r.kinds) - sum(
        r.pairs for r in plain.spans if "dropout" in r.kinds
    )
    assert extra == len(want) - len(spanning_pairs(frame_t, gaps))
    loose, _ = repair_source(src, measure=measure, measure_spanning=spanning, anchor_sigma_scale=3.0)
    gap = fixed.imu.gyro[rep.source_index < 0]
    assert np.abs(loose.imu.gyro[rep.source_index < 0] - gap).max() > 1e-4  # weighed down, they move it less

    def sig(r):
        return np.array([s.sigma_deg for s in r.spans if "dropout" in s.kinds])

    # the anchored rows shape the estimate but do not vouch for the span: its sigma as from the pieces alone
    np.testing.assert_allclose(sig(rep), sig(plain), rtol=0.05)


def test_within_reach_keeps_the_anchored_flows_over_a_small_turn():
    """Consecutive pairs turning 1 deg each: from frame 10, the flows reaching at most 4 frames (4 deg) are kept
    with a 4.5 deg reach, and a kept row (a piece) stays whatever its turn; invalid pairs count as no turn."""
    k = np.arange(30)
    rv = np.tile(np.radians([0.0, 1.0, 0.0]), (30, 1))
    sig = np.full(30, 0.001)
    sig[20] = np.inf
    pairs = PairRotations(k, k / 60.0, (k + 1) / 60.0, rv, sig)
    ab = np.array([[10, 12], [10, 14], [10, 15], [10, 19], [18, 23], [18, 24]])
    got = within_reach(ab, pairs, 4.5, keep=np.array([[10, 19]]))
    assert got.tolist() == [[10, 12], [10, 14], [10, 19], [18, 23]]  # 18-23: 4 valid pairs
    assert within_reach(ab, pairs, 100.0).tolist() == ab.tolist()

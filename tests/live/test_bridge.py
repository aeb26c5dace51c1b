"""IMU gaps bridged from the optical flow (:mod:`fwstab.live.bridge`): the track across a gap
(:meth:`fwstab.live.track.LiveTrack.bridge`), and replays of a synthetic clip whose log loses 0.5..0.8 s, their
real camera against the truth (``gt/trajectory.npz``), a gap over flat frames, and no gap at all."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from _shared import with_frames_edited
from fwstab.data.clip import Clip
from fwstab.geometry.rotations import qconj, qexp, qmul
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import OrientationTrack, integrate_gyro
from fwstab.live.feed import replay_feed
from fwstab.live.imu import ImuBuffer
from fwstab.live.replay import imu_replay
from fwstab.live.run import LiveOptions, causal_stream, run_live
from fwstab.live.track import LiveTrack
from fwstab.synth.generate import ClipSpec, VideoConfig

G0, G1 = 0.5, 0.8  # the gap (IMU clock)


def _deg(a, b):
    return np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0, 1)))


def _track(times, rate, gap_s=0.02):
    buf = ImuBuffer()
    for t in times:
        buf.add(t, rate)
    return LiveTrack(buf, gap_s=gap_s)


def test_the_track_waits_at_a_gap_and_the_gyro_goes_on_from_the_bridged_orientation():
    """Samples at 500 Hz, none on 0.1..0.3 s: the track stops at the gap; the bridge's knots (a constant rate)
    reach the first sample after it, and from there the gyro's integral goes on from the bridged orientation
    (no jump); the sync sees the gyro's samples only."""
    ts = np.r_[np.arange(0.0, 0.1, 0.002), np.arange(0.3, 0.4, 0.002)]
    tr = _track(ts, (0.0, 0.0, 1.0))
    tr.extend_to(0.2)
    assert tr.last == pytest.approx(0.098) and tr.waiting == pytest.approx(0.3)
    w = np.array([0.5, 0.0, 0.0])  # the flow's rate, unlike the gyro's
    tr.bridge(0.09, 0.11, w * 0.02, 0.25)  # a frame pair's rotation, continued to its last row (0.25)
    assert tr.last == pytest.approx(0.25) and tr.waiting is not None
    q = OrientationTrack(tr.t, tr.q).at(np.array([0.098, 0.25]))
    assert np.allclose(q[1], qmul(q[0], qexp(w * (0.25 - 0.098))), atol=1e-9)
    tr.bridge(0.24, 0.26, w * 0.02, 0.35)  # reaches the first sample after the gap: the gyro goes on
    tr.extend_to(1.0)
    assert tr.waiting is None and tr.t_real == ts[-1]
    at = OrientationTrack(tr.t, tr.q).at(np.array([0.3, ts[-1]]))
    gyro = integrate_gyro(ts[ts >= 0.3], np.tile([0.0, 0.0, 1.0], ((ts >= 0.3).sum(), 1)))
    assert _deg(qmul(qconj(at[0]), at[1]), gyro[-1]) < 1e-6
    at_024 = qmul(q[0], qexp(w * (0.24 - 0.098)))  # the second pair's composed from the track at its s_a
    assert _deg(at[0], qmul(at_024, qexp(w * 0.06))) < 1e-6
    assert len(tr.recent(0.0, 1.0).t) == len(ts)  # the bridged knots kept out


def test_late_samples_without_a_gap_replace_the_bridged_knots():
    ts = np.arange(0.0, 0.2, 0.002)
    tr = _track(ts[ts < 0.1], (0.0, 1.0, 0.0))
    tr.extend_to(0.2)
    tr.bridge(0.09, 0.11, np.array([0.02, 0.0, 0.0]), 0.12)  # the IMU late: this frame bridged
    assert tr.bridged.sum() > 0
    for t in ts[ts >= 0.1]:
        tr.buffer.add(t, (0.0, 1.0, 0.0))
    tr.extend_to(0.2)  # they come, contiguous: the gyro's integral, as if none had been late
    plain = integrate_gyro(ts, np.tile([0.0, 1.0, 0.0], (len(ts), 1)))
    assert tr.bridged.sum() == 0 and np.allclose(tr.t, ts) and np.abs(tr.q - plain).max() < 1e-12


def test_an_unbridged_gap_goes_on_by_the_rate_interpolation():
    ts = np.r_[np.arange(0.0, 0.1, 0.002), np.arange(0.3, 0.4, 0.002)]
    tr, plain = _track(ts, (0.0, 0.0, 1.0)), _track(ts, (0.0, 0.0, 1.0), gap_s=None)
    tr.extend_to(0.399), plain.extend_to(0.399)
    assert tr.waiting is not None
    tr.settle(0.2)  # a frame inside the gap: nothing to go on with
    assert tr.waiting is not None
    tr.settle(0.31)
    tr.extend_to(1.0)
    assert tr.waiting is None and np.array_equal(tr.t, plain.t) and np.abs(tr.q - plain.q).max() < 1e-12


@pytest.fixture
def clip320(synthetic_clip):
    return synthetic_clip(ClipSpec("roll", 21, VideoConfig(width=320, height=180, fps=60.0, duration_s=1.5)))


def _run(clip, tmp_path, gap=True, realtime=False, name="gap.mp4", **opts):
    """A replay with the true offset and the log less ``G0..G1`` (IMU clock)."""
    c = Clip.load(clip)
    imu, off = c.imu(), c.gt().time_offset
    keep = ((imu.t < G0) | (imu.t > G1)) if gap else np.ones(len(imu.t), bool)
    feed = replay_feed(str(clip), None, realtime=realtime, time_offset=off)
    log = ImuData(imu.t[keep], imu.gyro[keep], None if imu.accel is None else imu.accel[keep])
    if realtime:
        feed.readers = [imu_replay(log, feed.buffer, off, float(feed.times[0]), feed.clock0, True)]
    else:  # all in the buffer before the first frame: no reader thread to lag behind on a loaded machine
        for t, g, a in zip(log.t, log.gyro, log.accel if log.accel is not None else [None] * len(log.t), strict=True):
            feed.buffer.add(t, g, a)
        feed.buffer.close()
        feed.readers = []
    return run_live(feed, causal_stream(0.25, 3), str(tmp_path / name), LiveOptions(status=False, **opts))


def _errors(clip, res):
    """Degrees from the truth of the frames inside the gap and the 6 after it, both aligned at the last frame
    before; and the frames whose rows reach into the gap before the first sample after it."""
    c = Clip.load(clip)
    gt, ro = c.gt(), c.meta.readout
    t_imu = res.t - gt.time_offset  # the mid rows, IMU clock
    qt = OrientationTrack(gt.t, gt.q_true).at(res.t)
    k0 = int(np.flatnonzero(t_imu + ro / 2 < G0)[-1])
    e = _deg(qmul(qconj(res.q_real[k0])[None], res.q_real), qmul(qconj(qt[k0])[None], qt))
    inside = (t_imu > G0) & (t_imu < G1)
    after = np.flatnonzero(t_imu - ro / 2 > G1)[:6]
    imu = c.imu()
    pre, post = imu.t[imu.t < G0][-1], imu.t[imu.t > G1][0]
    need = t_imu + ro / 2  # each frame's last row
    n_gap = int(((need > pre) & (np.r_[-np.inf, need[:-1]] < post)).sum())
    return e[inside].max(), e[after].mean(), n_gap


def test_a_gap_bridged_from_the_flow_keeps_the_orientation_within_tenths_of_a_degree(clip320, tmp_path, caplog):
    """The roll clip loses 0.3 s of its log (47 deg of rotation): without the flow the orientation after the gap
    is 16 deg off the truth; bridged, 0.55 deg (the gyro's own drift over the same frames: 0.46), inside the gap
    0.57 at most. Every frame reaching into the gap is bridged and named in one warning."""
    plain = _run(clip320, tmp_path, name="plain.mp4", imu_bridge=False)
    with caplog.at_level(logging.WARNING, logger="fwstab.live.bridge"):
        res = _run(clip320, tmp_path)
    inside, after, n_gap = _errors(clip320, res)
    assert _errors(clip320, plain)[1] > 12.0 and plain.bridged == 0
    assert after < 0.8 and inside < 0.8
    assert res.bridged == n_gap and res.held == 0 and res.imu.gaps == 1 and res.stats.frames_out == 90
    assert 18 <= n_gap <= 21  # (20)
    warned = [r.getMessage() for r in caplog.records if "IMU gap" in r.getMessage()]
    assert len(warned) == 1 and f"{n_gap} bridged from the optical flow" in warned[0]
    assert res.summary()["imu_bridged_frames"] == n_gap


def test_a_gap_at_the_real_pace_is_bridged(live_clip, tmp_path):
    """The same gap replayed at its real pace (the frames wait ``imu_wait_s``, then are bridged) on the small
    test clip (192 px: its flow is coarser): 1.06 deg after the gap, 1.07 inside (16 and 25 held)."""
    res = _run(live_clip, tmp_path, realtime=True)
    inside, after, n_gap = _errors(live_clip, res)
    assert res.held == 0 and res.bridged == n_gap and res.stats.frames_out == 90
    assert after < 1.6 and inside < 1.6


def _flatten(clip, copy_clip, frames: range):
    """A copy of ``clip`` whose ``frames`` are one flat gray (nothing for the flow to follow)."""
    out = copy_clip(clip, "flat")

    def flat(i, img):
        if i in frames:
            img[:] = 128
        return img

    with_frames_edited(out, flat)
    return out


def test_a_gap_over_flat_frames_falls_back_to_holding(live_clip, copy_clip, tmp_path, caplog):
    """The frames of the gap are flat: the flow cannot tell, so each is held (counted, warned about), the track goes
    on across the gap by the rate interpolation, and every frame comes out."""
    clip = _flatten(live_clip, copy_clip, range(20, 50))
    with caplog.at_level(logging.WARNING, logger="fwstab.live.bridge"):
        res = _run(clip, tmp_path)
    _, after, n_gap = _errors(clip, res)
    # (the gap's last frame reaches past the first sample after it: the rate interpolation covers it)
    assert res.bridged == 0 and res.held == n_gap - 1 and res.stats.frames_out == 90
    assert after > 12.0  # as without the flow
    warned = [r.getMessage() for r in caplog.records]
    assert f"0 bridged from the optical flow, {n_gap - 1} held (the flow could not bridge them)" in warned[0]
    assert len(warned) == 1  # (not the IMU feed's end: a replay's log is all read at once)


def test_without_a_gap_the_run_is_the_same_bit_for_bit(live_clip, tmp_path):
    on = _run(live_clip, tmp_path, gap=False, name="on.mp4")
    off = _run(live_clip, tmp_path, gap=False, name="off.mp4", imu_bridge=False)
    assert on.bridged == 0 and on.held == 0
    for a, b in ((on.t, off.t), (on.q_real, off.q_real), (on.q_virtual, off.q_virtual)):
        assert np.array_equal(a, b)

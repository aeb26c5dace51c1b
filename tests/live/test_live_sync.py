"""The live offset over a long flight: the start-up estimate and the tracked ones follow a drifting IMU clock
(the sync thread's estimates driven directly with frame-pair rotations of a known motion plus flow-like noise;
the optical flow itself is exercised on video by the network tests)."""

from __future__ import annotations

import logging
from collections import deque

import numpy as np

from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO
from fwstab.geometry.rotations import qconj, qlog, qmul
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import OrientationTrack, integrate_gyro
from fwstab.live.sync import LiveSync, SyncOptions

FPS, RATE, READOUT = 60.0, 200.0, 0.01


def _flight(duration: float, drift: float, shift: float, seed: int = 0):
    """A camera turning by a few band-limited sines; its IMU timestamps ``t * (1 + drift) + shift`` (a clock
    running fast by ``drift``), so the true offset is ``t_video - t_imu = -(drift * t + shift)``."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration * RATE) + 1) / RATE
    f, ph, amp = rng.uniform(0.3, 6.0, (6, 3)), rng.uniform(0, 2 * np.pi, (6, 3)), rng.uniform(0.1, 0.5, (6, 3))
    gyro = (amp[None] * np.sin(2 * np.pi * f[None] * t[:, None, None] + ph[None])).sum(axis=1)
    track = OrientationTrack(t, integrate_gyro(t, gyro))
    starts = np.arange(int(duration * FPS) - 1) / FPS
    mid = starts + 0.5 * READOUT
    q = track.at(mid)
    rotvec = qlog(qmul(qconj(q[:-1]), q[1:])) + rng.normal(0, 5e-4, (len(q) - 1, 3))  # ~0.03 deg of flow noise
    imu = ImuData(t * (1.0 + drift) + shift, gyro)
    return starts, mid, rotvec, imu


def _drive(sync: LiveSync, starts, mid, rotvec, imu, truth) -> np.ndarray:
    """The live loop's side of the sync at 10 Hz (the slew's steps scale with the time), the thread's estimates
    run in place as they fall due; returns the offset in use minus the truth from the first estimate on."""
    opts = sync.opts
    sync._first, sync._next_due = 0.0, opts.startup_s
    err, k = [], 1
    for i in range(0, len(starts), 6):
        tv = starts[i]
        used = sync.offset_for(tv)
        if sync.estimates:
            err.append(used - truth(tv))
        if sync.due(tv):
            while k < len(mid) and mid[k] <= tv:  # the pairs measured so far, the last window_s of them
                sync._pairs.append((mid[k - 1], mid[k], rotvec[k - 1]))
                k += 1
            sync._pairs = deque(p for p in sync._pairs if p[1] >= tv - opts.window_s)
            t_imu = tv - used
            m = (imu.t >= t_imu - opts.window_s - opts.search_s) & (imu.t <= t_imu + 1.0)
            sync.request(tv, ImuData(imu.t[m], imu.gyro[m]))
            sync._estimate(*sync._jobs.get_nowait())
    return np.asarray(err)


def test_a_drifting_imu_clock_is_followed_over_a_long_flight():
    """Ten minutes with the IMU clock 100 ppm fast (60 ms over the flight, twice the tracking search): the offset
    in use stays within a fraction of a millisecond of the truth from the first estimate on, where the start-up
    estimate held would be 60 ms off at the end."""
    duration, drift, shift = 600.0, 1e-4, 100.0
    starts, mid, rotvec, imu = _flight(duration, drift, shift)
    opts = SyncOptions(mode="auto")  # conf/live.yaml's: start-up after 2 s, then every 2 s on the last 4 s
    truth = lambda tv: -(drift * tv + shift)  # noqa: E731
    sync = LiveSync(opts, WALKSNAIL_AVATAR_PRO.scaled(640, 360), READOUT, initial=truth(0.0) + 0.1)  # 100 ms off
    err = np.abs(_drive(sync, starts, mid, rotvec, imu, truth))
    assert len(sync.estimates) >= 290 and sync.rejected == 0
    assert abs(sync.estimates[0][1] - truth(sync.estimates[0][0])) < 5e-4  # the start-up search, 100 ms away
    assert err.max() < 1e-3 and np.median(err) < 2.5e-4  # (0.63 ms and 0.11 ms here)
    held = abs(sync.estimates[0][1] - truth(starts[-1]))
    assert held > 0.055  # the start-up estimate held to the end: 59.7 ms off (the drift accumulates)


def test_an_untrusted_start_up_estimate_keeps_the_offset_and_is_warned_about_once(caplog):
    """The IMU read in the wrong axes (its y as the camera's x: a wrong ``orientation``): no estimate reaches
    ``min_confidence`` (0.18 at start-up here), the offset stays the configured one, one warning says so and why."""
    starts, mid, rotvec, imu = _flight(20.0, 0.0, 100.0)
    wrong = np.c_[-rotvec[:, 1], rotvec[:, 0], rotvec[:, 2]]
    sync = LiveSync(SyncOptions(mode="auto"), WALKSNAIL_AVATAR_PRO.scaled(640, 360), READOUT, initial=-100.02)
    with caplog.at_level(logging.WARNING, logger="fwstab"):
        err = _drive(sync, starts, mid, wrong, imu, lambda tv: -100.0)
    assert len(err) == 0 and not sync.estimates and sync.rejected >= 8 and sync.offset_for(20.0) == -100.02
    said = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(said) == 1 and "start-up estimate is not trusted" in said[0] and "offset stays -100020.0 ms" in said[0]


def test_the_frame_pairs_across_an_imu_gap_are_left_out_of_an_estimate():
    """A window of 4 s whose log loses 1 s (2.5..3.5 s): the pairs across the gap (the gyro's integral there the
    rate interpolated over it) are left out; the estimate stays trusted and as close as without the gap (with them
    in: confidence 0.50, rejected)."""
    from fwstab.live.sync import clear_of_gaps

    _, mid, rotvec, imu = _flight(12.0, 0.0, 100.0, seed=2)
    keep = ~((imu.t - 100.0 > 2.5) & (imu.t - 100.0 < 3.5))
    tv, truth, search = 5.0, -100.0, (-100.02, -99.96)
    m = keep & (imu.t >= tv + 100.0 - 4.3) & (imu.t <= tv + 101.0)
    gapped = ImuData(imu.t[m], imu.gyro[m])
    k = [i for i in range(1, len(mid)) if tv - 4.0 <= mid[i] <= tv]
    s_a, s_b = mid[np.array(k) - 1], mid[k]
    clear = clear_of_gaps(gapped, s_a, s_b, search)
    # (a pair reaches the gap for an offset in the search: its IMU span [s_a - hi, s_b - lo] meets 102.5..103.5)
    assert not clear[(s_b > 2.485) & (s_a < 3.535)].any() and clear[(s_b < 2.475) | (s_a > 3.545)].all()
    sync = LiveSync(SyncOptions(mode="auto"), WALKSNAIL_AVATAR_PRO.scaled(640, 360), READOUT, initial=truth + 0.01)
    sync.estimates.append((0.0, truth + 0.01, 1.0))  # tracking: the search 30 ms around the offset in use
    sync._pairs = deque(zip(s_a, s_b, rotvec[np.array(k) - 1], strict=True))
    sync._estimate(gapped, search, tv)
    assert len(sync.estimates) == 2 and sync.rejected == 0
    assert sync.estimates[-1][2] > 0.9 and abs(sync.estimates[-1][1] - truth) < 5e-4  # (0.98, 0.15 ms)

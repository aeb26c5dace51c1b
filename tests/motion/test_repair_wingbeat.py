"""The wing beat as the repair's prior mean in a vibration burst (fwstab.motion.repair_wingbeat): a constructed
log whose drifting 7 Hz beat goes on through a 0.5 s burst, the beat's fit, the repair with and without it, a
log with no beat (no fit), and a burst whose energy dips for a moment detected as one."""

from __future__ import annotations

import math

import numpy as np

from fwstab.geometry.rotations import qangle, qconj, qlog, qmul
from fwstab.imu.data import ImuData
from fwstab.imu.faults import detect_faults, detect_vibration
from fwstab.imu.integrate import OrientationTrack, integrate_gyro
from fwstab.motion.repair import PairRotations, RepairConfig, repair_imu
from fwstab.motion.repair_wingbeat import fit_wingbeat

P = 1 / 500.0
T = np.arange(0.0, 3.0, P)
MID = np.arange(0.02, 2.98, 1 / 60.0)
B0, B1 = 1.2, 1.7


def _beat() -> np.ndarray:
    """A 7 Hz wing beat drifting by ±3 % (harmonics 0.35, 0.15), 2.5 / 0.8 / 1.5 rad/s per axis, on slow motion."""
    phi = 2 * np.pi * (7.0 * T + 0.2 * np.sin(2 * np.pi * T / 4.0))
    amp = np.array([2.5, 0.8, 1.5])
    harm = ((1, 1.0), (2, 0.35), (3, 0.15))
    rate = sum(h * amp[None, :] * np.sin(k * phi[:, None] + [0.0, 1.0, 2.0]) for k, h in harm)
    return rate + 0.3 * np.sin(2 * np.pi * 0.5 * T)[:, None] * [1.0, -0.5, 0.7]


def _burst_log(rng) -> tuple[np.ndarray, np.ndarray]:
    """The beat, gyro noise 0.005 rad/s, and a 0.5 s burst (1.5 rad/s RMS: 70 % a 180 Hz carrier, 30 % white)."""
    rate = _beat()
    g = rate + rng.normal(0.0, 0.005, rate.shape)
    m = (T >= B0) & (T <= B1)
    carrier = math.sqrt(2 * 0.7) * np.sin(2 * np.pi * 180.0 * T[m, None] + [0.3, 1.9, 4.0])
    g[m] += 1.5 * (carrier + math.sqrt(0.3) * rng.standard_normal((m.sum(), 3)))
    return rate, g


def _frame_errors(imu: ImuData, rate: np.ndarray) -> tuple[float, float]:
    """Over the frames inside the burst: the RMS per-frame rate error (deg/s) and the largest orientation error
    from the frame before it (deg) of ``imu`` against the true ``rate``."""
    k = np.flatnonzero((MID >= B0 - 1 / 60) & (MID <= B1 + 1 / 60))
    s = MID[k]
    est = OrientationTrack(imu.t, integrate_gyro(imu.t, imu.gyro)).at(s)
    tru = OrientationTrack(T, integrate_gyro(T, rate)).at(s)
    e = qlog(qmul(qconj(est[:-1]), est[1:])) - qlog(qmul(qconj(tru[:-1]), tru[1:]))
    rate_err = math.degrees(math.sqrt(float((e**2).sum(axis=1).mean()))) * 60.0
    a, b = qmul(qconj(est[:1]), est), qmul(qconj(tru[:1]), tru)
    return rate_err, math.degrees(float(qangle(qmul(qconj(a), b)).max()))


def test_wingbeat_fit_recovers_the_beat_through_the_burst():
    """Fitted on 0.5 s of clean gyro each side and the notched burst, the beat's fundamental is found within
    0.1 Hz of the instantaneous 6.80 Hz (6.84) and leaves 0.23 rad/s RMS of the true rate inside the burst
    (1.32 there, less its mean: the slow motion's slope and the beat's drift are what is left)."""
    rate, g = _burst_log(np.random.default_rng(0))
    vib = detect_vibration(T, g)
    assert len(vib) == 1
    clean = np.ones(T.size, bool)
    clean[vib[0].i0 : vib[0].i1 + 1] = False
    sig = np.where(clean, 0.005, 0.6)
    wb = fit_wingbeat(T, g, clean, sig, (vib[0].t0, vib[0].t1), 0.005)
    assert wb is not None and wb.explained > 0.98
    f_true = 7.0 + 0.2 * 2 * np.pi / 4.0 * np.cos(2 * np.pi * wb.t_c / 4.0)  # the instantaneous frequency there
    m = (T >= B0) & (T <= B1)
    resid = rate[m] - wb.evaluate(T[m])
    resid -= resid.mean(axis=0)  # the slow motion is the trend's (not part of the beat)
    truth = rate[m] - rate[m].mean(axis=0)
    assert abs(wb.f0 - f_true) < 0.1
    assert np.sqrt((resid**2).mean()) < 0.3 < 1.2 < np.sqrt((truth**2).mean())


def test_no_beat_no_fit():
    """A log of slow motion and noise only (no periodic beat): the fit explains little and none is returned,
    so the repair's prior stays the smoothness prior alone."""
    rng = np.random.default_rng(1)
    g = 0.3 * np.sin(2 * np.pi * 0.5 * T)[:, None] + rng.normal(0.0, 0.05, (T.size, 3))
    clean = (T < B0) | (T > B1)
    assert fit_wingbeat(T, g, clean, np.full(T.size, 0.05), (B0, B1), 0.05) is None


def test_burst_on_a_wing_beat_repaired_with_the_beat():
    """Over the burst's frames, the per-frame rate error (deg/s) and the worst orientation error (deg): the gyro
    alone (no frame rotations) raw 27.7 / 3.48, the smoothness prior alone 23.4 / 3.51, with the wing beat as
    its mean 20.3 / 3.37; with frame rotations of 0.05 deg noise 4.50 / 0.440 and 4.26 / 0.437. The gyro's white
    noise inside the beat's band (0.28 rad/s per axis below 30 Hz) is what neither removes."""
    rng = np.random.default_rng(2)
    rate, g = _burst_log(rng)
    imu = ImuData(T, g)
    vib = detect_vibration(T, g)
    faults = detect_faults(T, g)
    none = PairRotations(np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.zeros(0))
    raw = _frame_errors(imu, rate)
    cfg_off = RepairConfig(wingbeat=False)
    off = _frame_errors(repair_imu(imu, none, faults, vibration=vib, frame_t=MID, config=cfg_off)[0], rate)
    on = _frame_errors(repair_imu(imu, none, faults, vibration=vib, frame_t=MID)[0], rate)
    assert raw[0] > 25.0 and on[0] < 0.9 * off[0] and on[1] < off[1]
    sig = math.radians(0.05)
    tru = OrientationTrack(T, integrate_gyro(T, rate)).at(MID)
    f = qlog(qmul(qconj(tru[:-1]), tru[1:])) + rng.normal(0.0, sig, (len(MID) - 1, 3))
    pairs = PairRotations(np.arange(len(MID) - 1), MID[:-1], MID[1:], f, np.full(len(f), sig))
    cfg_off = RepairConfig(wingbeat=False, calibrate=False)  # vision taken as measured (no fault-free pairs)
    cfg_on = RepairConfig(calibrate=False)
    v_off = _frame_errors(repair_imu(imu, pairs, faults, vibration=vib, frame_t=MID, config=cfg_off)[0], rate)
    v_on = _frame_errors(repair_imu(imu, pairs, faults, vibration=vib, frame_t=MID, config=cfg_on)[0], rate)
    assert v_on[0] < 0.97 * v_off[0] and v_on[1] < 0.45


def test_a_burst_whose_energy_dips_is_one_span():
    """A 0.4 s burst whose noise stops for 90 ms in the middle: one span over all of it (the dip joined), not
    two with the dip's vibrating samples taken as clean between them."""
    rng = np.random.default_rng(3)
    g = _beat() + rng.normal(0.0, 0.005, (T.size, 3))
    m = (T >= 1.0) & (T <= 1.4) & ~((T > 1.155) & (T < 1.245))
    g[m] += 0.8 * rng.standard_normal((m.sum(), 3))
    assert len(detect_vibration(T, g, join_s=0.0)) == 2
    (s,) = detect_vibration(T, g)
    assert s.t0 < 1.0 and s.t1 > 1.4

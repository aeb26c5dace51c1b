"""The gyro repair from frame rotations (fwstab.motion.repair): constructed logs with exact answers (a turn hidden
in a 150 ms dropout, a clipped sinusoid, a bias step, weak vision the gyro must beat), a tiny faulted synthetic
clip end to end, and the clean log left alone (same object, no frame decoded)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from _shared import turn_error_deg
from fwstab.data.source import load_source
from fwstab.geometry.rolling_shutter import mid_row_time
from fwstab.geometry.rotations import qangle, qconj, qmul
from fwstab.imu.data import ImuData
from fwstab.imu.faults import detect_faults, detect_vibration
from fwstab.motion.repair import PairRotations, RepairConfig, repair_imu
from fwstab.motion.repair_solve import pair_rotations_of
from fwstab.motion.repair_source import repair_source
from fwstab.synth.faults import DropoutConfig, FaultsConfig, SaturationConfig, read_fault_truth
from fwstab.synth.generate import ClipSpec, VideoConfig

P = 1 / 500.0
FPS = 60.0
T = np.arange(0.0, 3.0, P)
MID = np.arange(0.02, 2.98, 1 / FPS)  # frame mid-row times


def _pairs(rate: np.ndarray, sigma_deg: float, rng, error: np.ndarray | float = 0.0) -> PairRotations:
    """Frame rotations of the true ``rate`` at frame rate, with white noise ``sigma_deg`` per axis (and
    ``error`` added, rad), declared with that sigma."""
    sig = math.radians(sigma_deg)
    f = pair_rotations_of(T, rate, MID[:-1], MID[1:])
    f = f + rng.normal(0.0, sig, f.shape) + error
    return PairRotations(np.arange(len(MID) - 1), MID[:-1], MID[1:], f, np.full(len(f), sig))


def _turn_error_deg(imu: ImuData, rate: np.ndarray, t0: float, t1: float) -> float:
    return turn_error_deg(imu, T, rate, t0, t1)


def test_turn_hidden_in_a_150ms_dropout_is_recovered():
    """A 10 degree turn that happens entirely while the log is missing (150 ms): the raw log's straight line
    across the gap misses it; frame rotations at 60 fps (0.03 deg noise) give it back within 0.3 deg."""
    rng = np.random.default_rng(1)
    rate = np.tile([0.3, -0.2, 0.1], (T.size, 1))
    gap = (T >= 1.2) & (T < 1.35)
    x = (T[gap] - 1.2) / 0.15
    rate[gap, 1] += math.radians(10.0) / 0.15 * (1 - np.cos(2 * np.pi * x))  # raised cosine, 10 deg in all
    g = rate + rng.normal(0.0, 0.005, rate.shape)
    imu = ImuData(T[~gap], g[~gap])
    faults = detect_faults(imu.t, imu.gyro)
    assert len(faults.dropouts) == 1 and faults.dropouts[0].samples == 75
    fixed, rep = repair_imu(imu, _pairs(rate, 0.03, rng), faults, frame_t=MID)
    assert len(fixed) == T.size and np.allclose(fixed.t[np.asarray(rep.source_index) < 0], T[gap])
    np.testing.assert_array_equal(fixed.gyro[rep.source_index >= 0], imu.gyro)  # the logged samples untouched
    assert _turn_error_deg(imu, rate, 1.15, 1.40) > 9.0
    assert _turn_error_deg(fixed, rate, 1.15, 1.40) < 0.3
    (span,) = rep.spans
    assert span.kinds == ("dropout",) and span.repaired and span.axes == "xyz"
    assert span.frames == (int(np.searchsorted(MID, 1.2)) - 1, int(np.searchsorted(MID, 1.348)))
    assert span.residual_deg < 0.1 < span.residual_raw_deg and span.sigma_deg < 0.3


def test_clipped_sinusoid_is_declipped_with_vision():
    """x swings at 4 rad/s (5 Hz) through a ±3.2 rad/s range: only the clipped x samples change, each to at
    least the full scale, and to within 0.05 rad/s RMS of the truth; each span's rotation, 1.2 deg short in the
    raw log, within 0.15 deg (0.05 on average; the frame rotations have 0.03 deg of noise)."""
    rng = np.random.default_rng(2)
    rate = np.stack([4.0 * np.sin(2 * np.pi * 5 * T), 0.5 * np.cos(2 * np.pi * 2 * T), np.full(T.size, 0.2)], 1)
    fs = 3.2
    g = np.clip(rate + rng.normal(0.0, 0.005, rate.shape), -fs, fs)
    imu = ImuData(T, g)
    faults = detect_faults(imu.t, imu.gyro)
    sat = faults.saturation_mask()
    assert sat[:, 0].sum() > 200 and not sat[:, 1:].any()
    fixed, rep = repair_imu(imu, _pairs(rate, 0.03, rng), faults, frame_t=MID)
    changed = fixed.gyro != imu.gyro
    assert not changed[~sat].any() and changed[sat].all()
    assert np.all(np.abs(fixed.gyro[sat]) >= fs)
    in_video = sat[:, 0] & (T > MID[0] + 0.05) & (T < MID[-1] - 0.05)
    err = fixed.gyro[in_video, 0] - rate[in_video, 0]
    raw = imu.gyro[in_video, 0] - rate[in_video, 0]
    assert np.sqrt(np.mean(err**2)) < 0.05 < 0.2 < np.sqrt(np.mean(raw**2))
    inside = [s for s in rep.spans if MID[0] + 0.05 < s.t0 and s.t1 < MID[-1] - 0.05]
    assert len(inside) >= 25 and all(s.kinds == ("saturation",) and s.axes == "x" for s in inside)
    e = [_turn_error_deg(fixed, rate, s.t0 - 0.01, s.t1 + 0.01) for s in inside]
    e_raw = [_turn_error_deg(imu, rate, s.t0 - 0.01, s.t1 + 0.01) for s in inside]
    assert max(e) < 0.15 and np.mean(e) < 0.05 and min(e_raw) > 1.0


def test_bias_step_is_estimated_and_removed():
    """A bias that steps by 0.05 rad/s (2.9 deg/s) on y at 1.5 s, with one vibration burst to repair: taken as
    the gyro's (``bias=True``) the offset is found either side of the step within 0.006 rad/s (what 30 frame
    pairs of 0.02 deg noise per knot allow) and removed."""
    rng = np.random.default_rng(3)
    rate = np.stack(
        [1.5 * np.sin(2 * np.pi * 4 * T), 0.8 * np.sin(2 * np.pi * 1.5 * T), 0.3 * np.sin(2 * np.pi * 2.3 * T + 0.5)],
        axis=1,
    )
    g = rate + rng.normal(0.0, 0.005, rate.shape)
    g[T >= 1.5, 1] += 0.05
    burst = (T > 2.4) & (T < 2.6)
    g[burst] += rng.normal(0.0, 1.0, (burst.sum(), 3))
    imu = ImuData(T, g)
    vib = detect_vibration(imu.t, imu.gyro)
    assert len(vib) == 1 and vib[0].t0 < 2.41 and vib[0].t1 > 2.59
    pairs = _pairs(rate, 0.02, rng)
    faults = detect_faults(T, g)
    fixed, rep = repair_imu(imu, pairs, faults, vibration=vib, frame_t=MID, config=RepairConfig(bias=True))
    assert rep.bias_removed
    for t, want in ((0.5, 0.0), (2.9, 0.05)):
        b = [np.interp(t, rep.bias_knots, rep.bias[:, a]) for a in range(3)]
        assert b == pytest.approx([0.0, want, 0.0], abs=0.006)
    for lo, hi in ((0.1, 0.9), (2.65, 2.95)):
        m = (T > lo) & (T < hi)
        assert np.abs((fixed.gyro - rate)[m].mean(axis=0)).max() < 0.006  # raw: 0.05 on y after the step
    # the burst: vision and the prior carry it (the gyro there is 1 rad/s of noise)
    assert np.sqrt(np.mean((fixed.gyro[burst] - rate[burst]) ** 2)) < 0.05
    # taken as the video's (the default), the log keeps its offset and only the burst changes
    fixed2, rep2 = repair_imu(imu, pairs, faults, vibration=vib, frame_t=MID)
    assert not rep2.bias_removed
    keep = np.ones(T.size, bool)
    keep[vib[0].i0 : vib[0].i1 + 1] = False
    np.testing.assert_array_equal(fixed2.gyro[keep], g[keep])
    assert np.sqrt(np.mean((fixed2.gyro[burst] - rate[burst] - [0, 0.05, 0]) ** 2)) < 0.05


def test_weak_vision_loses_to_the_gyro():
    """Frame rotations 1 deg off in every pair but declared weak (sigma 3 deg): the clipped peaks come from the
    gyro's own curvature (each span's rotation within 0.15 deg; 0.6 deg short raw), not from vision, and a
    dropout vision cannot bridge is reported unrepaired."""
    rng = np.random.default_rng(4)
    rate = np.stack([4.0 * np.sin(2 * np.pi * 3 * T), np.full(T.size, 0.1), 0.4 * np.sin(2 * np.pi * 0.7 * T)], 1)
    fs = 3.5
    g = np.clip(rate + rng.normal(0.0, 0.005, rate.shape), -fs, fs)
    gap = (T >= 2.0) & (T < 2.15)
    imu = ImuData(T[~gap], g[~gap])
    wrong = _pairs(rate, 3.0, rng, error=math.radians(1.0))
    fixed, rep = repair_imu(imu, wrong, detect_faults(imu.t, imu.gyro), frame_t=MID)
    sat = [s for s in rep.spans if s.kinds == ("saturation",) and MID[0] + 0.05 < s.t0 < MID[-1] - 0.05]
    assert len(sat) >= 12 and max(_turn_error_deg(fixed, rate, s.t0 - 0.01, s.t1 + 0.01) for s in sat) < 0.15
    assert min(_turn_error_deg(imu, rate, s.t0 - 0.01, s.t1 + 0.01) for s in sat) > 0.5
    (drop,) = [s for s in rep.spans if "dropout" in s.kinds]
    assert not drop.repaired and drop.sigma_deg > 0.5
    line = rep.warning("log.csv")
    assert line is not None and line.startswith("log.csv: 1 gyro fault span(s) could not be repaired")
    assert f"frames {drop.frames[0]}–{drop.frames[1]}" in line


SMALL = VideoConfig(width=320, height=180, fps=60.0, duration_s=2.0)
FAULTY = FaultsConfig(
    family="test",
    saturation=SaturationConfig(clipped_fraction=(0.05, 0.05)),
    dropouts=DropoutConfig(count=2, length_ms=(120.0, 150.0)),
)


def _mid_path(src) -> np.ndarray:
    t = mid_row_time(src.t_start, src.camera.height, src.readout)
    return src.track().at(t)


def test_faulted_clip_end_to_end(synthetic_clip):
    """A 2 s 320x180 clip whose gyro clips on 5 % of its samples and misses two 120-150 ms stretches: the
    repaired real path is closer to the truth everywhere, and the clip's cached IMU is the repaired one."""
    d = synthetic_clip(ClipSpec("architecture", 5, SMALL, faults=FAULTY))
    truth = read_fault_truth(d)
    assert truth is not None
    src = load_source(d, time_offset=float(truth.time_map.offset))
    fixed, rep = repair_source(src)
    assert fixed is not src and fixed.clip.imu() is fixed.imu
    assert len(fixed.imu) == len(src.imu) + sum(x["samples"] for x in truth.events["imu"]["dropouts"])
    kinds = {k for s in rep.spans for k in s.kinds}
    assert kinds == {"saturation", "dropout"} and not rep.unrepaired
    t = mid_row_time(src.t_start, src.camera.height, src.readout)
    q_true = src.clip.gt().true_track().at(t)

    def rate_err(q: np.ndarray) -> float:
        e = qangle(qmul(qconj(qmul(qconj(q[:-1]), q[1:])), qmul(qconj(q_true[:-1]), q_true[1:])))
        return math.degrees(float(np.sqrt(np.mean(e**2)))) * SMALL.fps

    raw, rep_err = rate_err(_mid_path(src)), rate_err(_mid_path(fixed))
    assert rep_err < 0.2 * raw  # measured: 73 -> 7 deg/s
    # the original samples keep their exact stamps
    idx = rep.source_index
    np.testing.assert_array_equal(fixed.imu.t[idx >= 0], src.imu.t)


def test_clean_log_is_left_alone(synthetic_clip):
    """No fault in the video: the same Source back, no flow measured, and repair_imu returns its input."""
    d = synthetic_clip(ClipSpec("architecture", 11, replace(SMALL, duration_s=1.0)))
    src = load_source(d, time_offset=0.0)

    def never(*_a, **_k):
        raise AssertionError("no frame rotation may be measured for a clean log")

    out, rep = repair_source(src, measure=never)
    assert out is src and not rep.changed and not rep.spans
    imu = src.imu
    none = PairRotations(np.zeros(0, int), np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.zeros(0))
    same, rep2 = repair_imu(imu, none, detect_faults(imu.t, imu.gyro))
    assert same is imu and not rep2.changed

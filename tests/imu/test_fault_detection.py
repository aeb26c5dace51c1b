"""IMU fault detection: saturation, dropouts and holes found with the right spans on constructed logs and on the
generator's faulted clips; nothing found on clean synthetic logs and on the real logs in ../shared."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from _shared import shared_dir
from fwstab.data.clip import read_imu_csv, write_imu_csv
from fwstab.imu.data import ImuData
from fwstab.imu.faults import (
    FaultReport,
    Span,
    detect_dropouts,
    detect_faults,
    detect_holes,
    detect_saturation,
    fault_warning,
)
from fwstab.synth.faults import FaultsConfig, JitterConfig, SaturationConfig, read_fault_truth
from fwstab.synth.flight import CATEGORIES, FlightConfig, FlightModel
from fwstab.synth.generate import ClipSpec, VideoConfig
from fwstab.synth.imu import ImuSynthConfig, synthesize_imu

RATE = 500.0
DT = 1.0 / RATE


def _runs(flag: np.ndarray) -> list[tuple[int, int]]:
    out, start = [], None
    for i, f in enumerate([*flag.tolist(), False]):
        if f and start is None:
            start = i
        elif not f and start is not None:
            out.append((start, i - 1))
            start = None
    return out


# ------------------------------------------------------------------------------------------ saturation
def test_saturation_spans_exact_on_a_clipped_sinusoid():
    t = np.arange(0.0, 2.0, DT)
    rng = np.random.default_rng(0)
    fs = math.radians(125.0)
    amp = np.array([1.3, 0.5, 1.05]) * fs  # y never reaches the full scale
    true = amp * np.sin(2 * np.pi * np.array([3.0, 5.0, 7.0]) * t[:, None] + np.array([0.0, 1.0, 2.0]))
    g = np.clip(true + rng.normal(0.0, 0.005, size=true.shape), -fs, fs)  # noise, then the sensor clips
    expect = np.abs(g) >= fs
    for spans_per_axis in (detect_saturation(t, g), detect_saturation(t, g, full_scale=fs)):
        for a in range(3):
            spans = spans_per_axis[a]
            assert [(s.i0, s.i1) for s in spans] == _runs(expect[:, a])
            for s in spans:
                assert (s.t0, s.t1) == (t[s.i0], t[s.i1])
                assert abs(s.level) == pytest.approx(fs) and s.samples == s.i1 - s.i0 + 1
                assert np.sign(s.level) == np.sign(g[s.i0, a])
    assert not detect_saturation(t, g)[1] and len(detect_saturation(t, g)[0]) == 12  # 3 Hz, 2 s: 6 up, 6 down
    # the report's mask and fraction are those samples
    rep = detect_faults(t, g)
    np.testing.assert_array_equal(rep.saturation_mask(), expect)
    assert rep.saturated_fraction == pytest.approx(expect.any(axis=1).mean())
    assert rep.full_scale()[0] == pytest.approx(fs) and rep.full_scale()[1] is None


def test_saturation_one_sided_and_offset_ceilings():
    """A firmware that subtracts a bias moves the two ceilings apart; each side is found at its own level."""
    t = np.arange(0.0, 1.0, DT)
    x = 3.0 * np.sin(2 * np.pi * 4 * t) + 0.4
    g = np.zeros((t.size, 3))
    g[:, 0] = np.clip(x, -2.5 + 0.02, 2.5 + 0.02)  # both sides clip, 0.04 rad/s apart
    g[:, 1] = np.clip(x, -10, 2.0)  # only the top clips
    sat = detect_saturation(t, g)
    assert {round(s.level, 6) for s in sat[0]} == {2.52, -2.48}
    assert {round(s.level, 6) for s in sat[1]} == {2.0}
    assert not sat[2]


def test_no_false_saturation_on_smooth_peaks_still_logs_and_quantized_counts():
    t = np.arange(0.0, 4.0, DT)
    rng = np.random.default_rng(1)
    smooth = 2.0 * np.sin(2 * np.pi * np.array([2.0, 3.0, 11.0]) * t[:, None])
    assert not any(detect_saturation(t, smooth + rng.normal(0, 0.005, smooth.shape)))
    lsb = 2000 / 32768 * math.pi / 180  # a ±2000 deg/s 16-bit gyro
    assert not any(detect_saturation(t, np.round(smooth / lsb) * lsb))
    still = np.round(rng.normal(0.0, 0.003, (t.size, 3)) / lsb) * lsb  # a resting, quantized sensor
    assert not any(detect_saturation(t, still))
    # ... but a known full scale flags even one sample there
    one = smooth.copy()
    one[100, 2] = 2.5
    assert [(s.i0, s.i1) for s in detect_saturation(t, one, full_scale=2.5)[2]] == [(100, 100)]


# ---------------------------------------------------------------------------------------- dropouts
def test_a_150ms_dropout_is_found_to_a_sample_at_both_ends():
    rng = np.random.default_rng(2)
    t_all = 10.0 + np.arange(0.0, 3.0, DT)
    for jitter in (0.0, 0.3e-3):
        t_all_j = t_all + np.clip(rng.normal(0.0, jitter, t_all.size), -0.4 * DT, 0.4 * DT)
        first, n_missing = 600, 75  # 150 ms
        keep = np.ones(t_all.size, bool)
        keep[first : first + n_missing] = False
        keep[1200] = False  # one lost sample: below a dropout (a gap of 2 periods)
        t = t_all_j[keep]
        (d,) = detect_dropouts(t)
        assert abs(d.t0 - t_all[first]) < DT and abs(d.t1 - t_all[first + n_missing - 1]) < DT
        assert abs(d.samples - n_missing) <= (1 if jitter else 0)  # jittered ends can round either way
        assert d.duration == pytest.approx(0.150, abs=DT)
        assert (d.i0, d.i1) == (first - 1, first)
        assert not detect_holes(t)


def test_holes_beyond_any_dropout_and_beyond_the_video():
    t = np.r_[np.arange(0.0, 1.0, DT), 1.8 + np.arange(0.0, 1.0, DT), 3.2 + np.arange(0.0, 0.5, DT)]
    (h,) = detect_holes(t)  # 0.8 s: no logger stalls that long
    assert h.t0 == pytest.approx(1.0) and h.t1 == pytest.approx(1.8 - DT)
    (d,) = detect_dropouts(t)  # the 0.4 s gap is a (long) dropout ...
    assert d.t0 == pytest.approx(2.8, abs=1e-9) and d.samples == 200  # 2.800 .. 3.198 s
    assert len(detect_holes(t, video_duration=0.3)) == 2  # ... but not for a 0.3 s video
    assert not detect_dropouts(t, video_duration=0.3)


def test_warning_line_names_where():
    t = np.arange(0.0, 4.0, DT)
    fs = math.radians(125.0)
    g = np.clip(1.2 * fs * np.sin(2 * np.pi * 2.0 * t)[:, None] * np.array([1.0, 0.1, 0.1]), -fs, fs)
    keep = np.ones(t.size, bool)
    keep[600:630] = keep[1500:1580] = False  # 60 ms, 160 ms
    rep = detect_faults(t[keep], g[keep])
    line = rep.warning("imu.csv")
    frac = 100 * rep.saturated_fraction
    first = rep.saturated[0][0]
    assert line == (
        f"imu.csv: gyro saturated at ±125.0 deg/s on {frac:.1f} % of samples "
        f"(x: {len(rep.saturated[0])} spans, {first.t0:.2f}–{first.t1:.2f} s, …); "
        "2 dropouts of 60–160 ms (first at 1.20 s)"
    )
    assert fault_warning(detect_faults(t, np.zeros_like(g))) is None
    holey = FaultReport(10, DT, ((), (), ()), (), (Span(1.002, 2.998, 5, 6, 998, 1.996),))
    assert holey.warning("log.csv") == "log.csv: 1 timestamp hole no dropout explains (longest 2.00 s after 1.00 s)"


# ------------------------------------------------------------------------------- generator and real logs
def test_clean_synthetic_logs_have_no_faults(tmp_path):
    for k, cat in enumerate(CATEGORIES):
        rng = np.random.default_rng(100 + k)
        flight = FlightModel(cat, FlightConfig(), rng, 5.0)
        simu = synthesize_imu(flight, ImuSynthConfig(), rng, (0.0, 4.0))
        write_imu_csv(tmp_path / "imu.csv", simu.imu)
        imu = read_imu_csv(tmp_path / "imu.csv")  # as the file keeps it (9 digits)
        rep = detect_faults(imu.t, imu.gyro, video_duration=4.0)
        assert rep.clean, (cat, rep.warning())


def test_generated_faults_are_detected(synthetic_clip):
    spec = ClipSpec("sky", 5, VideoConfig(width=160, height=90, fps=30.0, duration_s=2.0))
    faults = FaultsConfig(
        family="test",
        saturation=SaturationConfig(clipped_fraction=(0.05, 0.05)),
        jitter=JitterConfig(sigma_ms=0.3),
        dropouts=replace(FaultsConfig().dropouts, count=3),
    )
    d = synthetic_clip(replace(spec, faults=faults))
    imu = read_imu_csv(d / "imu.csv")
    truth = read_fault_truth(d)
    rep = detect_faults(imu.t, imu.gyro)
    np.testing.assert_array_equal(rep.saturation_mask(), truth.arrays["saturated"])
    drops = truth.events["imu"]["dropouts"]
    assert len(rep.dropouts) == len(drops) == 3
    for f, g in zip(rep.dropouts, drops, strict=True):  # on the log's clock, jittered stamps
        assert abs(f.t0 - g["t0_imu"]) < DT and abs(f.t1 - g["t1_imu"]) < DT and abs(f.samples - g["samples"]) <= 1
    fs = truth.events["imu"]["saturation"]["full_scale_dps"][0]
    assert f"gyro saturated at ±{fs:.1f} deg/s" in rep.warning() and "3 dropouts" in rep.warning()


def test_real_logs_have_no_faults():
    from fwstab.io.deepfvs import read_deepfvs
    from fwstab.io.telemetry import read_telemetry

    karma = read_telemetry(shared_dir("data", "real", "gopro-karma", "karma.mp4")).imu
    phone = np.loadtxt(shared_dir("data", "real", "phone-lhaippp", "gyro.csv"), delimiter=",", skiprows=1)
    deepfvs = read_deepfvs(shared_dir("data", "real", "deepfvs-sample")).imu
    for name, imu in (("karma", karma), ("phone", ImuData(phone[:, 0], phone[:, 1:4])), ("deepfvs", deepfvs)):
        rep = detect_faults(imu.t, imu.gyro, video_duration=3.0)
        assert rep.clean and rep.n_samples > 1000, (name, rep.warning(name))

"""``fwstab benchmark bands`` (the residual rate per frequency band) and ``fwstab benchmark floor`` (the sensing
floor), on a tiny synthetic dataset."""

from __future__ import annotations

import numpy as np
import pytest

from fwstab.benchmark.bands import band_edges, band_rms, benchmark_bands
from fwstab.benchmark.floor import benchmark_floor, sensing_floor
from fwstab.benchmark.pathlevel import mid_row_times, select_clips
from fwstab.errors import InputError
from fwstab.geometry.rotations import qexp, qmul


def test_band_rms_splits_a_sum_of_tones_and_keeps_the_energy():
    fps, n = 60.0, 240  # 4 s: the tones fall on FFT bins
    t = np.arange(n) / fps
    rate = np.stack([3.0 * np.sin(2 * np.pi * 0.25 * t), 4.0 * np.sin(2 * np.pi * 8.0 * t), np.full(n, 1.0)], 1)
    got = band_rms(rate, fps, band_edges([0.5, 1.25, 2.5, 5.0]))
    assert got[0] == pytest.approx(np.sqrt(4.5 + 1.0))  # the 0.25 Hz tone (RMS 3/sqrt 2) and the mean
    assert got[4] == pytest.approx(np.sqrt(8.0)) and got[1:4] == pytest.approx([0, 0, 0], abs=1e-12)
    assert np.sum(np.square(got)) == pytest.approx(np.mean(np.sum(rate**2, 1)))
    with pytest.raises(InputError, match="increasing positive"):
        band_edges([1.0, 0.5])


def test_band_energies_sum_to_the_squared_jitter(path_cfg):
    res = benchmark_bands(path_cfg("benchmark_bands", ["methods=[none,lowpass]", "sync=truth"]))
    assert [b[0] for b in res["bands_hz"]] == [0.0, 0.5, 1.25, 2.5, 5.0] and res["bands_hz"][-1][1] is None
    for name, p in res["paths"].items():
        for r in p["clips"]:
            assert np.sum(np.square(r["bands"])) == pytest.approx(r["jitter_deg_s"] ** 2, rel=1e-9), name
        assert np.sum(np.square(p["band_rms"])) == pytest.approx(np.mean([r["jitter_deg_s"] ** 2 for r in p["clips"]]))
    none, lp = res["paths"]["none"]["band_rms"], res["paths"]["lowpass"]["band_rms"]
    assert none[-1] ** 2 > 0.5 * sum(x * x for x in none)  # the input's shake is the wing beat, above 5 Hz
    assert lp[-1] < 0.1 * none[-1]  # the low-pass removes it


def test_the_floor_is_zero_on_the_true_path_and_bounds_the_smoothers(path_cfg):
    clip = select_clips(path_cfg("benchmark_floor"))[0]
    t = mid_row_times(clip)
    q_true = clip.gt().true_track().at(t, extrapolate=True)
    turned = qmul(qexp(np.array([[0.3, -0.2, 0.1]])), q_true)  # the truth in another world frame: no floor
    j_in, j0 = sensing_floor(clip, t, turned)
    assert j0 < 1e-6 and j_in > 10
    late = clip.gt().true_track().at(t - 0.01, extrapolate=True)  # a 10 ms sync error: a floor
    assert sensing_floor(clip, t, late)[1] > 1.0
    prepared = benchmark_floor(path_cfg("benchmark_floor", ["methods=[gyroflow_default,lowpass]"]))
    truth = benchmark_floor(path_cfg("benchmark_floor", ["sync=truth"]))
    assert all(r["sync_error_ms"] == 0 for r in truth["clips"]) and truth["mean"]["paths"] == {}
    for p, q in zip(prepared["clips"], truth["clips"], strict=True):
        assert abs(p["sync_error_ms"]) < 5 and p["input_jitter_deg_s"] == pytest.approx(q["input_jitter_deg_s"])
        assert p["floor_deg_s"] > 0.1 and max(p["paths"].values()) < p["ceiling_db"] + 0.5

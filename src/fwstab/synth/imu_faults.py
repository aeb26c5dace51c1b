"""The IMU side of the synthetic faults (:mod:`fwstab.synth.faults` has the families, their configs, the time
map and the ground-truth layout): :func:`apply_imu_faults` turns a clean synthetic IMU into the log a faulty
sensor writes, with the per-sample truth; :func:`time_map_truth` records the IMU-to-video clock map."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from fwstab.imu.data import ImuData
from fwstab.synth.faults import AXES, MAP_RATE_HZ, FaultsConfig, TimeMap, _r, fault_rng, place_spans
from fwstab.synth.imu import SynthImu


@dataclass(frozen=True)
class FaultedImu:
    imu: ImuData  # as logged: imu.csv axes and rows, logged stamps
    arrays: dict[str, np.ndarray]  # gt/faults.npz
    events: dict[str, Any]  # the "imu" and "time_map" sections of gt/faults.yaml


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def _runs(flag: np.ndarray) -> list[tuple[int, int]]:
    """``[first, last]`` index of every run of True."""
    f = np.concatenate([[False], flag.astype(bool), [False]])
    d = np.diff(f.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist(), strict=True))


def apply_imu_faults(
    simu: SynthImu, cfg: FaultsConfig, M: np.ndarray, seed: int, video_span: tuple[float, float], rate_hz: float
) -> FaultedImu:
    """The logged IMU of a clip with ``cfg``'s IMU faults (``simu``: the clean
    :class:`~fwstab.synth.imu.SynthImu` in camera axes, already sampled through the clock's time map; ``M``: the
    camera-from-IMU axis matrix). Families that are off change nothing: with none active the log is the
    clean one exactly."""
    t_imu = simu.imu.t
    n = len(t_imu)
    dt = 1.0 / rate_hz
    tv = simu.t_video if simu.t_video is not None else t_imu + simu.time_offset
    in_video = (tv >= video_span[0]) & (tv <= video_span[1])
    # bursts and dropouts are placed inside the video on its clock (so a clock fault does not move them) and
    # start at the first sample that measures that instant; they last their length on the IMU's clock
    T = video_span[1] - video_span[0]
    lo, hi = video_span[0] + 0.05 * T, video_span[1] - 0.05 * T

    def first_at(t_v: float) -> int:
        return int(np.argmax(tv >= t_v))

    true = simu.true_rate @ M
    clean = simu.imu.gyro @ M
    g = clean.copy()
    acc = None if simu.imu.accel is None else simu.imu.accel @ M
    bias = np.broadcast_to(np.asarray(simu.gyro_bias) @ M, (n, 3)).copy()
    vib = np.zeros((n, 3))
    A = np.eye(3)
    ev: dict[str, Any] = {}

    if cfg.misalignment.active:
        c, rng = cfg.misalignment, fault_rng(seed, "misalignment")
        s = rng.normal(0.0, c.scale_error, size=3) if c.scale_error > 0 else np.zeros(3)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = _rotation(axis, math.radians(c.angle_deg))
        A = np.diag(1.0 + s) @ R
        g = g + true @ (A - np.eye(3)).T
        if acc is not None and simu.true_accel is not None:
            acc = acc + (simu.true_accel @ M) @ (R - np.eye(3)).T
        ev["misalignment"] = {
            "scale": [_r(1 + x, 6) for x in s],
            "angle_deg": _r(c.angle_deg, 6),
            "axis": [_r(x, 6) for x in axis],
            "matrix": [[_r(x, 9) for x in row] for row in A],
        }
    if cfg.bias_walk.active:
        rng = fault_rng(seed, "bias_walk")
        inc = rng.normal(0.0, cfg.bias_walk.rate * math.sqrt(dt), size=(n, 3))
        inc[0] = 0.0
        walk = np.cumsum(inc, axis=0)
        g += walk
        bias += walk
        ev["bias_walk"] = {"rate": float(cfg.bias_walk.rate), "max_abs": [_r(x, 6) for x in np.abs(walk).max(0)]}
    if cfg.vibration.active:
        c, rng = cfg.vibration, fault_rng(seed, "vibration")
        lengths = rng.uniform(*c.duration_s, size=c.count)
        spans = place_spans(rng, lengths, lo, hi, 0.1, "vibration bursts")
        bursts: list[dict[str, float]] = []
        for a_v, b_v in spans:
            amp, f = float(rng.uniform(*c.amplitude)), float(rng.uniform(*c.freq_hz))
            a = float(t_imu[first_at(a_v)])
            b = a + (b_v - a_v)
            sel = (t_imu >= a) & (t_imu <= b)
            x = (t_imu[sel] - a) / (b - a)
            edge = 0.1
            win = np.where(x < edge, 0.5 - 0.5 * np.cos(np.pi * x / edge), 1.0)
            win = np.where(x > 1 - edge, 0.5 - 0.5 * np.cos(np.pi * (1 - x) / edge), win)
            phase = rng.uniform(0, 2 * np.pi, size=3)
            carrier = math.sqrt(2 * 0.7) * np.sin(2 * np.pi * f * (t_imu[sel, None] - a) + phase)
            broad = math.sqrt(0.3) * rng.standard_normal((int(sel.sum()), 3))
            vib[sel] = amp * win[:, None] * (carrier + broad)
            k = np.flatnonzero(sel)
            bursts.append(
                {
                    "t0": _r(tv[k[0]]),
                    "t1": _r(tv[k[-1]]),
                    "amplitude": _r(amp),
                    "freq_hz": _r(f, 3),
                    "t0_imu": _r(t_imu[k[0]]),
                    "t1_imu": _r(t_imu[k[-1]]),
                }
            )
        g += vib
        ev["vibration"] = bursts
    full_scale = np.full(3, np.inf)
    saturated = np.zeros((n, 3), bool)
    if cfg.saturation.active:
        c = cfg.saturation
        if c.full_scale_dps is not None:
            full_scale = np.radians(np.broadcast_to(np.asarray(c.full_scale_dps, dtype=np.float64), (3,))).copy()
        else:
            rng = fault_rng(seed, "saturation")
            frac = float(rng.uniform(*c.clipped_fraction))
            peak = np.abs(g[in_video]).max(axis=1)
            full_scale = np.full(3, float(np.quantile(peak, 1.0 - frac)))
        saturated = np.abs(g) >= full_scale
        g = np.clip(g, -full_scale, full_scale)
    t_log = t_imu.copy()
    if cfg.jitter.active:
        rng = fault_rng(seed, "jitter")
        j = np.clip(rng.normal(0.0, cfg.jitter.sigma_ms * 1e-3, size=n), -0.4 * dt, 0.4 * dt)
        t_log = t_imu + j
        ev["jitter"] = {"sigma_ms": float(cfg.jitter.sigma_ms), "max_abs_ms": _r(np.abs(j).max() * 1e3, 4)}
    keep = np.ones(n, bool)
    if cfg.dropouts.active:
        c, rng = cfg.dropouts, fault_rng(seed, "dropouts")
        lengths = rng.uniform(*c.length_ms, size=c.count) * 1e-3
        spans = place_spans(rng, lengths, lo, hi, c.min_gap_ms * 1e-3, "dropouts")
        drops = []
        for (a, _), L in zip(spans, lengths, strict=True):
            i0 = first_at(a)
            k = max(1, int(round(L * rate_hz)))
            keep[i0 : i0 + k] = False
            drops.append(
                {
                    "t0": _r(tv[i0]),
                    "t1": _r(tv[i0 + k - 1]),
                    "samples": k,
                    "duration_s": _r(k * dt),
                    "t0_imu": _r(t_imu[i0]),
                    "t1_imu": _r(t_imu[i0 + k - 1]),
                }
            )
        ev["dropouts"] = sorted(drops, key=lambda d: d["t0_imu"])

    idx = np.flatnonzero(keep)
    sat_k = saturated[idx]
    if cfg.saturation.active:
        vid_k = in_video[idx]
        ev["saturation"] = {
            "full_scale_dps": [_r(math.degrees(x), 4) for x in full_scale],
            "fraction": _r(sat_k[vid_k].any(1).mean(), 5),
            "fraction_log": _r(sat_k.any(1).mean(), 5),
            "fraction_axis": [_r(x, 5) for x in sat_k[vid_k].mean(0)],
            "spans": {
                ax: [[_r(tv[idx[a]]), _r(tv[idx[b]])] for a, b in _runs(sat_k[:, i])] for i, ax in enumerate(AXES)
            },
        }
    ev["rows"] = int(idx.size)
    ev["samples"] = int(n)
    imu = ImuData(t_log[idx], g[idx], None if acc is None else acc[idx])
    arrays = {
        "t_log": t_log[idx],
        "t_imu": t_imu[idx],
        "t_video": tv[idx],
        "sample": idx.astype(np.int64),
        "rate_true": true[idx],
        "gyro_clean": clean[idx],
        "bias": bias[idx],
        "vibration": vib[idx],
        "saturated": sat_k,
        "full_scale": full_scale,
        "misalignment": A,
    }
    return FaultedImu(imu, arrays, {"imu": ev})


def time_map_truth(tmap: TimeMap, t_imu: np.ndarray, video_span: tuple[float, float]):
    """The ``time_map`` section of faults.yaml and the map's arrays of faults.npz (``t_imu``: every generated
    sample's IMU-clock time)."""
    tv = tmap(t_imu)
    grid = np.arange(t_imu[0], t_imu[-1], 1.0 / MAP_RATE_HZ)
    steps = []
    for tau, size, tvs in zip(tmap.step_t_imu, tmap.step_size, tmap.step_t_video(), strict=True):
        st = {"t_imu": _r(tau), "t_video": _r(tvs), "size_s": _r(size)}
        if size > 0:
            st["unmeasured"] = [_r(tvs), _r(tvs + size)]
        else:
            st["remeasured"] = [_r(tvs + size), _r(tvs)]
        steps.append(st)
    inside = (tv >= video_span[0]) & (tv <= video_span[1])
    off = tv[inside] - t_imu[inside]
    section = {
        "offset_s": _r(tmap.offset, 9),
        "drift_ppm": _r(tmap.drift * 1e6, 4),
        "steps": steps,
        "offset_in_video_s": [_r(off.min(), 9), _r(off.max(), 9)],
    }
    arrays = {
        "map_t_imu": grid,
        "map_t_video": tmap(grid),
        "offset": np.float64(tmap.offset),
        "drift": np.float64(tmap.drift),
        "step_t_imu": np.asarray(tmap.step_t_imu, dtype=np.float64),
        "step_size": np.asarray(tmap.step_size, dtype=np.float64),
    }
    return section, arrays

"""IMU synthesis from a :class:`~fwstab.synth.flight.FlightModel` (SPEC 4).

Sample ``k`` is stamped ``t_k`` on the IMU clock and measures the motion at video time ``t_k + time_offset``
(the clip's unknown offset, kept in the ground truth). Gyro: ``(1 + scale_error) ω + bias + white noise``;
accelerometer: specific force ``R(q)^T (a_world - g_world)`` (g along world +y, i.e. down) plus bias and
white noise. Noise is given per sample (standard deviation at the configured rate).

With a clock fault (:class:`~fwstab.synth.faults.TimeMap`: drift and steps) sample ``k`` measures the motion
at ``t_video = time_map(t_k)`` instead, and the log is lengthened so it still covers the video with the same
margins. The draws from ``rng`` are the same with or without it (the noise of samples beyond the clean
log's count comes from ``extra_rng``), so what is drawn after the IMU (foreground objects) is unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from fwstab.geometry.quaternion import quat_conj, quat_rotate
from fwstab.imu.data import ImuData
from fwstab.synth.flight import FlightModel

GRAVITY = 9.80665


@dataclass(frozen=True)
class ImuSynthConfig:
    rate_hz: float = 500.0
    gyro_noise: float = 0.005  # rad/s per sample (1 sigma)
    gyro_bias: float = 0.01  # rad/s, 1-sigma of the per-axis constant bias
    gyro_scale_error: float = 0.0  # 1-sigma of the per-axis scale error (0 = none)
    accel_noise: float = 0.05  # m/s^2 per sample
    accel_bias: float = 0.05  # m/s^2
    time_offset_s: tuple[float, float] = (-0.2, 0.2)  # the clip's true offset, drawn uniformly
    margin_s: float = 0.5  # IMU log extends this far beyond the video on both sides


class ClockMap(Protocol):
    """IMU clock -> video clock (:class:`fwstab.synth.faults.TimeMap`)."""

    def __call__(self, t_imu: np.ndarray) -> np.ndarray: ...

    def imu_span(self, video_span: tuple[float, float]) -> tuple[float, float]: ...


@dataclass(frozen=True)
class SynthImu:
    imu: ImuData  # measured, IMU clock, camera axes
    time_offset: float  # t_video = t_imu + time_offset
    gyro_bias: np.ndarray
    gyro_scale: np.ndarray
    true_rate: np.ndarray  # noise-free body rate at the samples (N, 3)
    t_video: np.ndarray | None = None  # (N,) video time each sample measures (None: imu.t + time_offset)
    true_accel: np.ndarray | None = None  # noise-free specific force at the samples (N, 3)


def _grid(t0: float, t1: float, dt: float) -> np.ndarray:
    return np.round(t0 / dt) * dt + np.arange(int(np.ceil((t1 - t0) / dt)) + 1) * dt


def _normal(rng: np.random.Generator, extra: np.random.Generator | None, sigma: float, n_drawn: int, n: int):
    """``n`` rows of 3-axis white noise; exactly ``n_drawn`` rows come from ``rng`` (the rest from ``extra``)."""
    x = rng.normal(0.0, sigma, size=(n_drawn, 3))
    if n <= n_drawn:
        return x[:n]
    assert extra is not None
    return np.vstack([x, extra.normal(0.0, sigma, size=(n - n_drawn, 3))])


def synthesize_imu(
    flight: FlightModel,
    cfg: ImuSynthConfig,
    rng: np.random.Generator,
    video_span: tuple[float, float],
    time_map: Callable[[float], ClockMap] | None = None,
    extra_rng: np.random.Generator | None = None,
) -> SynthImu:
    """The clip's IMU. ``time_map(offset)``: the clock fault's :class:`~fwstab.synth.faults.TimeMap` built
    around the drawn constant offset (None: ``t_video = t_imu + offset``); ``extra_rng`` then supplies the
    noise of the samples the longer log adds."""
    offset = float(rng.uniform(*cfg.time_offset_s))
    dt = 1.0 / cfg.rate_hz
    t0 = video_span[0] - offset - cfg.margin_s - abs(offset)
    t1 = video_span[1] - offset + cfg.margin_s + abs(offset)
    t_imu = _grid(t0, t1, dt)
    n_drawn = len(t_imu)
    tmap = None if time_map is None else time_map(offset)
    if tmap is None:
        tv = t_imu + offset
    else:
        lo, hi = tmap.imu_span(video_span)
        t_imu = _grid(lo - cfg.margin_s - abs(offset), hi + cfg.margin_s + abs(offset), dt)
        tv = tmap(t_imu)
    n = len(t_imu)
    w = flight.body_rate(tv)
    bias = rng.normal(0.0, cfg.gyro_bias, size=3)
    scale = 1.0 + rng.normal(0.0, cfg.gyro_scale_error, size=3) if cfg.gyro_scale_error > 0 else np.ones(3)
    noise = _normal(rng, extra_rng, cfg.gyro_noise, n_drawn, n)
    gyro = w * scale + bias + noise
    q = torch.as_tensor(flight.true(tv))
    f_world = torch.as_tensor(flight.world_accel(tv) - np.array([0.0, GRAVITY, 0.0]))
    f_body = quat_rotate(quat_conj(q), f_world).numpy()
    acc_bias = rng.normal(0.0, cfg.accel_bias, size=3)
    acc = f_body + acc_bias + _normal(rng, extra_rng, cfg.accel_noise, n_drawn, n)
    return SynthImu(ImuData(t_imu, gyro, acc), offset, bias, scale, w, tv, f_body)

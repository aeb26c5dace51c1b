"""Sensor and video faults for synthetic clips, with their exact ground truth (SPEC 4).

Real logs lie: gyros saturate, rows drop out, clocks drift and step, biases wander, vibration bursts, axes are
misaligned, timestamps jitter; videos blur, go dark, haze over, block up. A :class:`FaultsConfig` (Hydra group
``synth/faults``: ``none`` and one option per family below, plus ``mixed``) injects any combination into a
clip. Every draw comes from the clip seed through a stream of its own per family (:func:`fault_rng`), so a
fault never changes the clean signals (flight, scene, foreground, IMU noise) nor another family's draws; with
``none`` every written file is the clean generator's, byte for byte.

IMU families (in this order, in the IMU's own axes = the columns of ``imu.csv``)
    - ``clock``: the IMU clock drifts and steps: sample ``k`` (IMU clock ``t_k``) measures the motion at
      ``t_video = (1 + drift) t_k + offset + Σ_j size_j [t_k >= step_t_imu_j]`` (:class:`TimeMap`; ``offset`` is
      the clip's constant offset, ``drift`` = ppm * 1e-6; drift > 0: the IMU clock runs slow). A step of
      ``size > 0`` leaves ``size`` seconds of motion unmeasured (a joined log lost time); ``size < 0`` makes the
      log measure ``|size|`` seconds of motion again (overlapping joined logs). Logged stamps stay regular.
    - ``misalignment``: ``gyro = A ω + (clean errors)``, ``A = diag(1 + s) R``: per-axis scale error ``s`` and
      a small rotation ``R`` of the IMU frame (the accelerometer is rotated by ``R`` too).
    - ``bias_walk``: bias instability, a random walk ``b(t)`` (rad/s/√s), zero at the first sample.
    - ``vibration``: bursts of high-frequency noise (RMS ``amplitude`` rad/s per axis, 70 % of the power in a
      carrier at ``freq_hz`` aliased by the IMU rate as a real one is, 30 % broadband; raised-cosine edges).
    - ``saturation``: the gyro clips at ``±full_scale`` per axis, as a sensor does (values beyond read exactly
      the full scale); ``full_scale_dps`` fixed, or set per clip so that ``clipped_fraction`` of the samples
      inside the video have an axis clipped.
    - ``jitter``: logged timestamp = true IMU-clock time + white noise (clipped to ±0.4 sample periods, so the
      order is kept).
    - ``dropouts``: runs of rows missing from ``imu.csv`` (placed inside the video).

Video families
    - ``blur``: each frame is the average of sub-exposure renders over ``exposure_s`` centred on each row's
      read time (the motion blur of that motion; the count adapts so no step exceeds ``max_step_px``).
    - ``low_light``: exposure gain ``gain`` and sensor noise ``sqrt(read_noise² + shot_noise · level)``.
    - ``haze``: contrast loss toward a veil colour, ``x (1 - amount) + amount · colour``.
    - ``compression``: H.264 at ``crf``.

Ground truth written beside the clean one (only when a fault is on; ``gt/info.yaml`` then has ``faults:
<family>``). Clocks: "video" = the video clock; "IMU" = the IMU's own clock without jitter; "logged" = the
stamps in ``imu.csv``. Axes: the columns of ``imu.csv`` (the IMU's axes; ``imu_orientation`` maps them to the
camera's). Spans are ``[first, last]`` affected sample times (seconds).

``gt/faults.yaml``::

    family, config (the active families' parameters)
    time_map: offset_s, drift_ppm, steps [{t_imu, t_video, size_s, unmeasured | remeasured: [t0, t1]}],
              offset_in_video_s: [min, max] of t_video - t_imu over the video
    imu: rows (in imu.csv), samples (generated), and per active family its events in video-clock seconds:
         saturation {full_scale_dps [x, y, z], fraction (any axis; in the video / in the log), fraction_axis,
                     spans {x, y, z: [[t0, t1], ...]}}
         dropouts [{t0, t1, samples, duration_s, t0_imu, t1_imu}],
         vibration [{t0, t1, amplitude, freq_hz, t0_imu, t1_imu}] (placed on the IMU clock),
         bias_walk {rate, max_abs}, misalignment {scale, angle_deg, axis, matrix}, jitter {sigma_ms, max_abs_ms}
    video: blur {exposure_s, subframes {min, max, mean}}, low_light, haze, compression (their parameters)

``gt/faults.npz`` (row ``k`` of every per-sample array is row ``k`` of ``imu.csv``)::

    t_log (N,)        logged timestamp (as written; IMU clock + jitter)
    t_imu (N,)        true IMU-clock time of the sample
    t_video (N,)      video time the sample measures (= time_map(t_imu))
    sample (N,) int   index among the generated samples (a jump = a dropout)
    rate_true (N, 3)  true body rate (rad/s, imu.csv axes)
    gyro_clean (N, 3) what the IMU logs without faults (scale, constant bias, white noise)
    bias (N, 3)       total gyro bias (constant + walk)
    vibration (N, 3)  the burst signal added (rad/s)
    saturated (N, 3)  bool, the axis read its full scale
    full_scale (3,)   rad/s (inf: no saturation)
    misalignment (3, 3) A
    map_t_imu, map_t_video (M,)  the time map sampled at 1 kHz over the log (IMU clock -> video clock)
    offset (), drift (), step_t_imu (S,), step_size (S,)  the map's parameters (exact: :class:`TimeMap`)

:func:`read_fault_truth` loads both (None for a clean clip, where ``t_video = t_imu + time_offset``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fwstab.errors import InputError
from fwstab.imu.data import ImuData
from fwstab.synth.imu import SynthImu

#: RNG stream per family (and for the samples a longer, drifting log adds): fixed numbers, never reused.
STREAMS = {
    "samples": 0,
    "saturation": 1,
    "dropouts": 2,
    "clock": 3,
    "bias_walk": 4,
    "vibration": 5,
    "misalignment": 6,
    "jitter": 7,
    "low_light": 8,
}
_FAULTS_KEY = 0x46415554  # "FAUT": separates the fault streams from every other use of the clip seed
MAP_RATE_HZ = 1000.0
AXES = ("x", "y", "z")


def fault_rng(seed: int, stream: str) -> np.random.Generator:
    """The clip's random stream for one fault family (deterministic from the clip seed)."""
    return np.random.default_rng([int(seed), _FAULTS_KEY, STREAMS[stream]])


# ------------------------------------------------------------------------------------------------ config
@dataclass(frozen=True)
class SaturationConfig:
    full_scale_dps: float | tuple[float, float, float] | None = None  # deg/s, one or per axis; None = by fraction
    clipped_fraction: tuple[float, float] | None = None  # drawn per clip: fraction of video samples clipped

    @property
    def active(self) -> bool:
        return self.full_scale_dps is not None or self.clipped_fraction is not None


@dataclass(frozen=True)
class DropoutConfig:
    count: int = 0  # dropouts per clip, inside the video
    length_ms: tuple[float, float] = (60.0, 160.0)
    min_gap_ms: float = 100.0  # logged time between two dropouts at least

    @property
    def active(self) -> bool:
        return self.count > 0


@dataclass(frozen=True)
class ClockConfig:
    drift_ppm: tuple[float, float] = (0.0, 0.0)  # magnitude drawn per clip, random sign
    steps: int = 0  # offset steps inside the video
    step_ms: tuple[float, float] = (25.0, 300.0)  # magnitude drawn per step, random sign

    @property
    def active(self) -> bool:
        return self.steps > 0 or max(abs(self.drift_ppm[0]), abs(self.drift_ppm[1])) > 0


@dataclass(frozen=True)
class BiasWalkConfig:
    rate: float = 0.0  # rad/s/√s: the walk's standard deviation after 1 s

    @property
    def active(self) -> bool:
        return self.rate > 0


@dataclass(frozen=True)
class VibrationConfig:
    count: int = 0  # bursts per clip, inside the video
    amplitude: tuple[float, float] = (0.5, 2.0)  # rad/s RMS per axis within a burst
    duration_s: tuple[float, float] = (0.2, 0.6)
    freq_hz: tuple[float, float] = (60.0, 240.0)  # carrier

    @property
    def active(self) -> bool:
        return self.count > 0


@dataclass(frozen=True)
class MisalignmentConfig:
    scale_error: float = 0.0  # 1 sigma per axis
    angle_deg: float = 0.0  # rotation of the IMU frame about a random axis

    @property
    def active(self) -> bool:
        return self.scale_error > 0 or self.angle_deg > 0


@dataclass(frozen=True)
class JitterConfig:
    sigma_ms: float = 0.0  # per logged timestamp, 1 sigma

    @property
    def active(self) -> bool:
        return self.sigma_ms > 0


@dataclass(frozen=True)
class BlurConfig:
    exposure_s: float = 0.0  # 0 = off (instantaneous rows)
    max_step_px: float = 0.5  # largest image motion between two sub-exposures
    max_subframes: int = 32

    @property
    def active(self) -> bool:
        return self.exposure_s > 0


@dataclass(frozen=True)
class LowLightConfig:
    gain: float = 1.0  # exposure gain on the rendered radiance
    read_noise: float = 0.0  # grey levels, 1 sigma (added to the video's pixel_noise)
    shot_noise: float = 0.0  # variance per grey level of signal

    @property
    def active(self) -> bool:
        return self.gain != 1.0 or self.read_noise > 0 or self.shot_noise > 0


@dataclass(frozen=True)
class HazeConfig:
    amount: float = 0.0  # 0..1 toward the veil
    colour_bgr: tuple[float, float, float] = (205.0, 200.0, 195.0)

    @property
    def active(self) -> bool:
        return self.amount > 0


@dataclass(frozen=True)
class CompressionConfig:
    crf: int | None = None  # H.264 CRF replacing the video's

    @property
    def active(self) -> bool:
        return self.crf is not None


IMU_FAMILIES = ("clock", "misalignment", "bias_walk", "vibration", "saturation", "jitter", "dropouts")
VIDEO_FAMILIES = ("blur", "low_light", "haze", "compression")


@dataclass(frozen=True)
class FaultsConfig:
    """Which faults a clip gets (``family`` names the option; what is injected is every active part)."""

    family: str = "none"
    saturation: SaturationConfig = field(default_factory=SaturationConfig)
    dropouts: DropoutConfig = field(default_factory=DropoutConfig)
    clock: ClockConfig = field(default_factory=ClockConfig)
    bias_walk: BiasWalkConfig = field(default_factory=BiasWalkConfig)
    vibration: VibrationConfig = field(default_factory=VibrationConfig)
    misalignment: MisalignmentConfig = field(default_factory=MisalignmentConfig)
    jitter: JitterConfig = field(default_factory=JitterConfig)
    blur: BlurConfig = field(default_factory=BlurConfig)
    low_light: LowLightConfig = field(default_factory=LowLightConfig)
    haze: HazeConfig = field(default_factory=HazeConfig)
    compression: CompressionConfig = field(default_factory=CompressionConfig)

    def __post_init__(self) -> None:
        fs = self.saturation.full_scale_dps
        if isinstance(fs, list):
            object.__setattr__(self, "saturation", dataclasses.replace(self.saturation, full_scale_dps=tuple(fs)))

    def active(self) -> tuple[str, ...]:
        return tuple(f for f in IMU_FAMILIES + VIDEO_FAMILIES if getattr(self, f).active)

    @property
    def any(self) -> bool:
        return bool(self.active())

    @property
    def video_active(self) -> bool:
        return any(getattr(self, f).active for f in VIDEO_FAMILIES)

    def active_config(self) -> dict[str, Any]:
        return {f: _plain(dataclasses.asdict(getattr(self, f))) for f in self.active()}


def _plain(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x)
    if isinstance(x, (np.integer, int)) and not isinstance(x, bool):
        return int(x)
    return x


# -------------------------------------------------------------------------------------------- time map
@dataclass(frozen=True)
class TimeMap:
    """``t_video = (1 + drift) t_imu + offset + Σ_j step_size_j [t_imu >= step_t_imu_j]`` (seconds)."""

    offset: float
    drift: float = 0.0  # dimensionless (ppm * 1e-6)
    step_t_imu: tuple[float, ...] = ()
    step_size: tuple[float, ...] = ()

    def __call__(self, t_imu: np.ndarray) -> np.ndarray:
        t = np.asarray(t_imu, dtype=np.float64)
        out = (1.0 + self.drift) * t + self.offset
        for tau, size in zip(self.step_t_imu, self.step_size, strict=True):
            out = out + np.where(t >= tau, size, 0.0)
        return out

    @classmethod
    def from_video_steps(cls, offset: float, drift: float, step_t_video: np.ndarray, step_size: np.ndarray) -> TimeMap:
        """Steps given where they happen on the video clock (the video time just before each jump)."""
        order = np.argsort(step_t_video)
        taus, done = [], 0.0
        for j in order:
            taus.append((float(step_t_video[j]) - offset - done) / (1.0 + drift))
            done += float(step_size[j])
        return cls(float(offset), float(drift), tuple(taus), tuple(float(step_size[j]) for j in order))

    def step_t_video(self) -> list[float]:
        """Video time just before each jump."""
        return [float(self(np.array([tau]))[0]) - s for tau, s in zip(self.step_t_imu, self.step_size, strict=True)]

    def imu_span(self, video_span: tuple[float, float]) -> tuple[float, float]:
        """IMU-clock times that surely cover ``video_span`` on every branch of the map."""
        sums = np.concatenate([[0.0], np.cumsum(self.step_size)])
        lo = (video_span[0] - self.offset - sums) / (1.0 + self.drift)
        hi = (video_span[1] - self.offset - sums) / (1.0 + self.drift)
        return float(lo.min()), float(hi.max())


def draw_time_map_factory(cfg: ClockConfig, seed: int, video_span: tuple[float, float]) -> Callable[[float], TimeMap]:
    """A function ``offset -> TimeMap`` for :func:`~fwstab.synth.imu.synthesize_imu` (the drift and steps are
    drawn here, from the clock stream; the constant offset is the clean generator's)."""
    rng = fault_rng(seed, "clock")
    ppm = float(rng.uniform(*cfg.drift_ppm)) * float(rng.choice([-1.0, 1.0]))
    sizes = rng.uniform(*cfg.step_ms, size=cfg.steps) * 1e-3 * rng.choice([-1.0, 1.0], size=cfg.steps)
    T = video_span[1] - video_span[0]
    where = place_spans(
        rng,
        np.zeros(cfg.steps),
        video_span[0] + 0.2 * T,
        video_span[1] - 0.2 * T,
        float(np.abs(sizes).max(initial=0.0)) + 0.1,
        "clock steps",
    )
    times = np.array([s for s, _ in where])

    def make(offset: float) -> TimeMap:
        return TimeMap.from_video_steps(offset, ppm * 1e-6, times, sizes)

    return make


def place_spans(
    rng: np.random.Generator, lengths: np.ndarray, lo: float, hi: float, min_gap: float, what: str
) -> list[tuple[float, float]]:
    """Non-overlapping ``[start, start + length]`` inside ``[lo, hi]``, at least ``min_gap`` apart, in the
    order drawn (uniform starts, rejection)."""
    spans: list[tuple[float, float]] = []
    for L in np.asarray(lengths, dtype=np.float64).tolist():
        placed = False
        for _ in range(2000 if hi - L >= lo else 0):
            s = float(rng.uniform(lo, hi - L))
            if all(s + L + min_gap <= a or s >= b + min_gap for a, b in spans):
                spans.append((s, s + L))
                placed = True
                break
        if not placed:
            raise InputError(
                None,
                f"synth.faults: cannot place {len(lengths)} {what} of up to {float(np.max(lengths)):.3g} s "
                f"in the {hi - lo:.3g} s available (a longer video, or fewer)",
            )
    return spans


# ------------------------------------------------------------------------------------------ IMU faults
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


def _r(x: float, nd: int = 6) -> float:
    return round(float(x), nd)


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


# ---------------------------------------------------------------------------------------- video faults
def blur_subframes(cfg: BlurConfig, rate: float, reach_px: float) -> int:
    """Sub-exposures for a frame whose camera turns at ``rate`` rad/s (``reach_px``: pixels per radian at the
    image's far edge), so that no step between two exceeds ``max_step_px``."""
    px = rate * cfg.exposure_s * reach_px
    return int(min(max(1, math.ceil(px / cfg.max_step_px)), cfg.max_subframes))


def blur_offsets(cfg: BlurConfig, k: int) -> np.ndarray:
    """Sub-exposure times relative to each row's read time, centred: ``(j + 0.5) / k · e - e / 2``."""
    return (np.arange(k) + 0.5) / k * cfg.exposure_s - 0.5 * cfg.exposure_s


def degrade_frame(cfg: FaultsConfig, img: np.ndarray, clean_noise: np.ndarray | None, rng: np.random.Generator):
    """A rendered frame (float32 BGR levels, blur already averaged) through haze, low light and the sensor's
    noise (``clean_noise``: the clean generator's draw for this frame, grey levels) -> uint8."""
    x = img.astype(np.float32, copy=True)
    if cfg.haze.active:
        a = np.float32(cfg.haze.amount)
        x = x * (1 - a) + a * np.asarray(cfg.haze.colour_bgr, np.float32)
    if cfg.low_light.active:
        c = cfg.low_light
        x = x * np.float32(c.gain)
        var = np.float32(c.read_noise**2) + np.float32(c.shot_noise) * np.maximum(x, 0)
        x = x + np.sqrt(var) * rng.standard_normal(x.shape, dtype=np.float32)
    if clean_noise is not None:
        x = x + clean_noise
    return np.clip(np.rint(x), 0, 255).astype(np.uint8)


def video_truth(cfg: FaultsConfig, subframes: list[int]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if cfg.blur.active:
        s = np.asarray(subframes)
        out["blur"] = {
            "exposure_s": float(cfg.blur.exposure_s),
            "subframes": {"min": int(s.min()), "max": int(s.max()), "mean": _r(s.mean(), 3)},
        }
    for f in ("low_light", "haze", "compression"):
        if getattr(cfg, f).active:
            out[f] = _plain(dataclasses.asdict(getattr(cfg, f)))
    return out


# ------------------------------------------------------------------------------------------------ write
def write_fault_truth(gt: Path, cfg: FaultsConfig, events: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
    doc = {"family": cfg.family, "config": cfg.active_config(), **events}
    (gt / "faults.yaml").write_text(yaml.safe_dump(_plain(doc), sort_keys=False, width=120, default_flow_style=None))
    np.savez(gt / "faults.npz", **arrays)


@dataclass(frozen=True)
class FaultTruth:
    """A faulted clip's ``gt/faults.yaml`` (:attr:`events`) and ``gt/faults.npz`` (:attr:`arrays`)."""

    family: str
    events: dict[str, Any]
    arrays: dict[str, np.ndarray]

    @property
    def time_map(self) -> TimeMap:
        a = self.arrays
        return TimeMap(
            float(a["offset"]), float(a["drift"]), tuple(a["step_t_imu"].tolist()), tuple(a["step_size"].tolist())
        )


def read_fault_truth(clip_dir: str | Path) -> FaultTruth | None:
    """The fault ground truth of a synthetic clip folder, or None when it has none (a clean clip)."""
    gt = Path(clip_dir) / "gt"
    if not (gt / "faults.npz").exists():
        return None
    events = yaml.safe_load((gt / "faults.yaml").read_text())
    with np.load(gt / "faults.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return FaultTruth(str(events["family"]), events, arrays)

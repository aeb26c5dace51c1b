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

The IMU side is :mod:`fwstab.synth.imu_faults`. :func:`read_fault_truth` loads both (None for a clean clip, where
``t_video = t_imu + time_offset``).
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


def _r(x: float, nd: int = 6) -> float:
    return round(float(x), nd)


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

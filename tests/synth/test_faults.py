"""Fault injection in the synthetic world: each family (conf/synth/faults/) is injected with its configured
magnitude, measured on the written files against the ground truth; ``none`` changes nothing; everything is
deterministic from the clip seed and a fault never changes the clean signals."""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from omegaconf import OmegaConf

import fwstab.synth.generate as generate
from fwstab.apps.hydra_app import compose_config
from fwstab.config import to_dataclass
from fwstab.data import Clip
from fwstab.data.clip import read_imu_csv
from fwstab.errors import InputError
from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO
from fwstab.imu.faults import detect_dropouts, detect_saturation
from fwstab.io.video import VideoWriter, iter_frames
from fwstab.synth.faults import FaultsConfig, TimeMap, read_fault_truth
from fwstab.synth.generate import ClipSpec, VideoConfig, generate_clip
from fwstab.synth.scene import procedural_scene

TINY = VideoConfig(width=160, height=90, fps=30.0, duration_s=2.0)
SPEC = ClipSpec("sky", 5, TINY)  # a lively flight: wing beat 6.6 deg at 7 Hz
STILL = replace(TINY, pixel_noise=0.0, crf=10)  # for image measurements: no sensor noise, near-lossless


def family(name: str, *overrides: str) -> FaultsConfig:
    """The ``synth/faults=<name>`` option as the app composes it, with ``synth.faults.<key>=<value>`` overrides."""
    over = [f"synth/faults={name}"] + [f"synth.faults.{o}" for o in overrides]
    return to_dataclass(FaultsConfig, compose_config("synthesize", over).synth.faults, "synth.faults")


@dataclass
class Made:
    dir: Path
    frames: np.ndarray  # (N, H, W, 3) uint8: what the encoder was given

    @property
    def clip(self) -> Clip:
        return Clip.load(self.dir)

    def npz(self) -> dict[str, np.ndarray]:
        truth = read_fault_truth(self.dir)
        assert truth is not None
        return truth.arrays

    def events(self) -> dict:
        return yaml.safe_load((self.dir / "gt" / "faults.yaml").read_text())


@pytest.fixture(scope="module")
def make(tmp_path_factory):
    root = tmp_path_factory.mktemp("faults")
    made: dict[str, Made] = {}

    def gen(spec: ClipSpec) -> Made:
        key = repr(spec)
        if key not in made:
            frames: list[np.ndarray] = []

            class Recording(VideoWriter):
                def write(self, image: np.ndarray, fmt: str = "bgr24") -> None:
                    frames.append(image.copy())
                    super().write(image, fmt)

            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(generate, "VideoWriter", Recording)
                d = generate_clip(root / f"clip-{len(made):02d}", spec, WALKSNAIL_AVATAR_PRO, procedural_scene)
            made[key] = Made(d, np.stack(frames))
        return made[key]

    return gen


def _files(d: Path, skip=("video.mp4",)) -> dict[str, bytes]:
    return {
        p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file() and p.name not in skip
    }


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


# ---------------------------------------------------------------------------------------------- none
def test_none_is_the_clean_generator(make):
    cfg = family("none")
    assert cfg == FaultsConfig() and not cfg.any
    clean = make(SPEC)
    again = make(replace(SPEC, faults=FaultsConfig(family="none")))
    assert _files(clean.dir) == _files(again.dir)  # every file but the encoded video, byte for byte
    assert _digest(clean.frames) == _digest(again.frames)  # and the frames the encoder got
    assert not (clean.dir / "gt" / "faults.yaml").exists() and read_fault_truth(clean.dir) is None
    assert "faults" not in yaml.safe_load((clean.dir / "gt" / "info.yaml").read_text())


def test_imu_faults_leave_the_video_and_video_faults_the_imu(make):
    clean = make(SPEC)
    imu_only = make(replace(SPEC, faults=family("mixed", "blur.exposure_s=0.0", "compression.crf=null")))
    assert _digest(imu_only.frames) == _digest(clean.frames)
    for f in ("gt/rows.npy", "gt/trajectory.npz", "frames.csv", "meta.yaml"):
        assert (imu_only.dir / f).read_bytes() == (clean.dir / f).read_bytes(), f
    hazy = make(replace(SPEC, faults=family("haze")))
    assert (hazy.dir / "imu.csv").read_bytes() == (clean.dir / "imu.csv").read_bytes()
    assert yaml.safe_load((hazy.dir / "gt" / "info.yaml").read_text())["faults"] == "haze"
    # the clean measurement recorded beside a faulted one is the clean clip's log
    sat = make(replace(SPEC, faults=family("saturation")))
    clean_gyro = read_imu_csv(clean.dir / "imu.csv").gyro  # imu.csv keeps 9 significant digits
    np.testing.assert_allclose(sat.npz()["gyro_clean"], clean_gyro, rtol=1e-8, atol=1e-12)


def test_deterministic_from_the_seed(make, tmp_path):
    spec = replace(SPEC, faults=family("mixed", "blur.exposure_s=0.0"))
    a = make(spec)
    b = generate_clip(tmp_path / "b", spec, WALKSNAIL_AVATAR_PRO, procedural_scene)
    c = generate_clip(tmp_path / "c", replace(spec, seed=6), WALKSNAIL_AVATAR_PRO, procedural_scene)
    assert _files(a.dir) == _files(b)
    assert (a.dir / "gt" / "faults.yaml").read_bytes() != (c / "gt" / "faults.yaml").read_bytes()
    # each family draws from its own stream: the dropouts of "mixed" alone and together are the same
    # (placed on the video clock: the clock fault of "mixed" moves them by under a sample)
    only = make(replace(SPEC, faults=family("dropouts", "dropouts.count=2")))
    drops_a, drops_o = a.events()["imu"]["dropouts"], only.events()["imu"]["dropouts"]
    assert len(drops_a) == len(drops_o) == 2
    for da, do in zip(drops_a, drops_o, strict=True):
        assert abs(da["t0"] - do["t0"]) <= 0.002 and da["samples"] == do["samples"]


# ------------------------------------------------------------------------------------------ IMU side
def test_saturation_clips_the_configured_fraction(make):
    m = make(replace(SPEC, faults=family("saturation")))
    imu = read_imu_csv(m.dir / "imu.csv")
    z, ev = m.npz(), m.events()["imu"]["saturation"]
    fs = z["full_scale"]
    assert np.all(fs == fs[0]) and ev["full_scale_dps"][0] == pytest.approx(math.degrees(fs[0]), abs=1e-3)
    at_ceiling = np.abs(imu.gyro) >= fs * (1 - 1e-9)  # measured on the file: readings stuck at the full scale
    np.testing.assert_array_equal(at_ceiling, z["saturated"])
    assert np.abs(imu.gyro).max() <= fs[0] * (1 + 1e-9)
    inside = (z["t_video"] >= 0) & (z["t_video"] <= m.clip.video_span()[1])
    frac = at_ceiling[inside].any(axis=1).mean()
    assert 0.03 <= frac <= 0.10 and frac == pytest.approx(ev["fraction"], abs=1e-4)
    # the truth keeps the rate the sensor could not read: beyond the full scale wherever it clipped
    assert np.all(np.abs(z["rate_true"][z["saturated"]]) > 0.9 * fs[0])
    spans = ev["spans"]["x"]
    assert len(spans) >= 3 and all(t1 >= t0 for t0, t1 in spans)
    # a fixed full scale (deg/s per axis) is applied as given
    fixed = make(replace(SPEC, faults=family("saturation", "saturation.full_scale_dps=[200.0,1000.0,1000.0]")))
    g = read_imu_csv(fixed.dir / "imu.csv").gyro
    assert np.degrees(np.abs(g[:, 0]).max()) == pytest.approx(200.0, rel=1e-7)
    assert not fixed.npz()["saturated"][:, 1:].any()


def test_dropouts_remove_rows(make):
    m = make(replace(SPEC, faults=family("dropouts")))
    imu = read_imu_csv(m.dir / "imu.csv")
    ev = m.events()["imu"]
    drops = ev["dropouts"]
    assert len(drops) == 4
    assert ev["rows"] == len(imu) == ev["samples"] - sum(d["samples"] for d in drops)
    gaps = np.diff(imu.t)
    big = np.flatnonzero(gaps > 0.01)
    assert big.size == 4
    for k, d in zip(big, drops, strict=True):
        missing = int(round(gaps[k] * 500)) - 1
        assert missing == d["samples"]
        assert 0.06 - 0.002 <= missing / 500 <= 0.16 + 0.002  # 60-160 ms, to a sample
        assert imu.t[k] + 0.002 == pytest.approx(d["t0_imu"], abs=1e-6)
    # the detector finds each one to a sample period at both ends
    found = detect_dropouts(imu.t)
    assert len(found) == 4
    for f, d in zip(found, drops, strict=True):
        assert abs(f.t0 - d["t0_imu"]) < 0.002 and abs(f.t1 - d["t1_imu"]) < 0.002 and f.samples == d["samples"]


def test_clock_drift_and_step(make):
    m = make(replace(SPEC, faults=family("clock")))
    z, tm = m.npz(), m.events()["time_map"]
    ppm, (step,) = tm["drift_ppm"], tm["steps"]
    assert 500 <= abs(ppm) <= 2000 and 0.025 <= abs(step["size_s"]) <= 0.3
    t_imu, t_video = z["t_imu"], z["t_video"]
    before, after = t_imu < step["t_imu"], t_imu >= step["t_imu"]
    for sel in (before, after):
        slope = np.polyfit(t_imu[sel], t_video[sel], 1)[0]
        assert slope - 1 == pytest.approx(ppm * 1e-6, abs=1e-9)
    jump = (t_video - (1 + ppm * 1e-6) * t_imu)[after][0] - (t_video - (1 + ppm * 1e-6) * t_imu)[before][-1]
    assert jump == pytest.approx(step["size_s"], abs=1e-6)
    # the dense map and the exact one agree; the stamps stay regular (the step is invisible in the log)
    tmap = read_fault_truth(m.dir).time_map
    np.testing.assert_allclose(tmap(z["map_t_imu"]), z["map_t_video"], atol=1e-12)
    np.testing.assert_allclose(tmap(t_imu), t_video, atol=1e-12)
    assert np.ptp(np.diff(read_imu_csv(m.dir / "imu.csv").t)) < 1e-6
    # physics: the logged gyro measures the true motion at t_video, not at t_imu + the constant offset
    gt = m.clip.gt()
    tt = gt.true_track()
    w = tt.angular_velocity()
    mid = 0.5 * (tt.t[1:] + tt.t[:-1])
    g = read_imu_csv(m.dir / "imu.csv").gyro - np.asarray(gt.info["gyro_bias"])
    inside = (t_video > 0.05) & (t_video < 1.9)

    def err(tv):
        ref = np.stack([np.interp(tv[inside], mid, w[:, a]) for a in range(3)], axis=1)
        return float(np.sqrt(((g[inside] - ref) ** 2).mean()))

    assert err(t_video) < 0.012  # white noise 0.005 rad/s per axis + 2 kHz resampling
    assert err(t_imu + gt.time_offset) > 3 * err(t_video)
    # the log still covers the video with margin, drifted and stepped
    assert t_video.min() < -0.4 and t_video.max() > m.clip.video_span()[1] + 0.4


def test_bias_walk_vibration_misalignment_jitter(make):
    dt = 1 / 500
    walk = make(replace(SPEC, faults=family("bias_walk")))
    z = walk.npz()
    g = read_imu_csv(walk.dir / "imu.csv").gyro
    inc = np.diff(g - z["gyro_clean"], axis=0)
    assert inc.std() == pytest.approx(0.002 * math.sqrt(dt), rel=0.06)  # rad/s/√s at 500 Hz
    np.testing.assert_allclose(g - z["gyro_clean"], z["bias"] - z["bias"][0], atol=1e-8)

    vib = make(replace(SPEC, faults=family("vibration")))
    z, bursts = vib.npz(), vib.events()["imu"]["vibration"]
    extra = read_imu_csv(vib.dir / "imu.csv").gyro - z["gyro_clean"]
    assert len(bursts) == 2
    quiet = np.ones(len(extra), bool)
    for b in bursts:
        assert 0.2 - dt <= b["t1_imu"] - b["t0_imu"] <= 0.6 and 0.5 <= b["amplitude"] <= 2.0
        sel = (z["t_imu"] >= b["t0_imu"] - 1e-6) & (z["t_imu"] <= b["t1_imu"] + 1e-6)  # the yaml keeps 1 µs
        quiet &= ~sel
        core = sel & (z["t_imu"] > b["t0_imu"] + 0.15 * (b["t1_imu"] - b["t0_imu"]))
        core &= z["t_imu"] < b["t1_imu"] - 0.15 * (b["t1_imu"] - b["t0_imu"])
        assert np.sqrt((extra[core] ** 2).mean()) == pytest.approx(b["amplitude"], rel=0.15)
        # the carrier, aliased by the 500 Hz sampling, dominates the burst's spectrum
        x = extra[core, 0]
        f = np.fft.rfftfreq(x.size, dt)[np.argmax(np.abs(np.fft.rfft(x)))]
        alias = abs(b["freq_hz"] - 500 * round(b["freq_hz"] / 500))
        assert abs(f - alias) < 2.5 / (x.size * dt)
    assert np.abs(extra[quiet]).max() < 1e-8  # nothing outside the bursts (imu.csv keeps 9 digits)

    mis = make(replace(SPEC, faults=family("misalignment")))
    z, ev = mis.npz(), mis.events()["imu"]["misalignment"]
    g = read_imu_csv(mis.dir / "imu.csv").gyro
    X = np.c_[z["rate_true"], np.ones(len(g))]  # fit g = A w + b: recovers the injected A
    A_fit = np.linalg.lstsq(X, g, rcond=None)[0][:3].T
    np.testing.assert_allclose(A_fit, np.asarray(ev["matrix"]), atol=2e-4)
    U, _, Vt = np.linalg.svd(np.asarray(ev["matrix"]) / np.asarray(ev["scale"])[:, None])
    angle = math.degrees(math.acos((np.trace(U @ Vt) - 1) / 2))
    assert angle == pytest.approx(3.0, abs=0.05)

    jit = make(replace(SPEC, faults=family("jitter")))
    z = jit.npz()
    t = read_imu_csv(jit.dir / "imu.csv").t
    e = t - z["t_imu"]
    assert e.std() == pytest.approx(0.3e-3, rel=0.1) and np.abs(e).max() <= 0.4 * dt + 1e-9
    assert np.all(np.diff(t) > 0)
    assert np.abs(np.diff(z["t_imu"]) - dt).max() < 1e-9  # the samples themselves stay regular


def test_mixed_has_every_imu_fault_and_is_detected(make):
    m = make(replace(SPEC, faults=family("mixed", "blur.exposure_s=0.0")))
    ev = m.events()
    assert set(ev["config"]) == {
        "clock",
        "misalignment",
        "bias_walk",
        "vibration",
        "saturation",
        "jitter",
        "dropouts",
        "compression",
    }
    imu = read_imu_csv(m.dir / "imu.csv")
    z = m.npz()
    sat = detect_saturation(imu.t, imu.gyro)
    found = np.zeros_like(z["saturated"])
    for a, spans in enumerate(sat):
        for s in spans:
            found[s.i0 : s.i1 + 1, a] = True
    np.testing.assert_array_equal(found, z["saturated"])
    assert len(detect_dropouts(imu.t)) == len(ev["imu"]["dropouts"]) == 2


def test_too_many_events_for_the_clip_is_one_clear_error(tmp_path):
    spec = replace(SPEC, video=replace(TINY, duration_s=0.5), faults=family("dropouts", "dropouts.count=12"))
    with pytest.raises(InputError, match="cannot place 12 dropouts"):
        generate_clip(tmp_path / "x", spec, WALKSNAIL_AVATAR_PRO, procedural_scene)
    assert not (tmp_path / "x").exists()


def test_time_map_inverse_covers_every_branch():
    tm = TimeMap.from_video_steps(0.1, 1e-3, np.array([1.0, 2.0]), np.array([-0.3, 0.2]))
    assert tm.step_t_video() == pytest.approx([1.0, 2.0])
    lo, hi = tm.imu_span((0.0, 3.0))
    t = np.linspace(lo, hi, 20001)
    v = tm(t)
    assert v.min() <= 0.0 and v.max() >= 3.0


# ---------------------------------------------------------------------------------------- video side
def _sharpness(img: np.ndarray) -> float:
    g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(np.float64)
    return float(cv2.Laplacian(g, cv2.CV_64F).var())


def test_blur_grows_with_angular_speed(make):
    spec = replace(SPEC, video=STILL)
    clean, blur = make(spec), make(replace(spec, faults=family("blur")))
    ev = blur.events()["video"]["blur"]
    assert ev["exposure_s"] == 0.012 and ev["subframes"]["max"] > ev["subframes"]["min"] >= 1
    assert blur.clip.frame_times().exposure[0] == pytest.approx(0.012)
    ratio = np.array([_sharpness(b) / _sharpness(c) for b, c in zip(blur.frames, clean.frames, strict=True)])
    gt = clean.clip.gt()
    w = np.linalg.norm(gt.true_track().angular_velocity(), axis=1)
    mid = 0.5 * (gt.t[1:] + gt.t[:-1])
    t_mid = clean.clip.frame_times().t_start + 0.5 * clean.clip.meta.readout
    speed = np.interp(t_mid, mid, w)
    rank = np.corrcoef(np.argsort(np.argsort(speed)), np.argsort(np.argsort(ratio)))[0, 1]
    assert rank < -0.8, rank  # the faster the turn, the more detail is lost
    slow, fast = speed < np.quantile(speed, 0.25), speed > np.quantile(speed, 0.75)
    assert ratio[fast].mean() < 0.6 * ratio[slow].mean() and ratio.max() < 1.0
    # a real blur: the average of the motion, so the frame keeps its mean and stays near the sharp one
    assert np.abs(blur.frames.mean() - clean.frames.mean()) < 0.5


def test_low_light_haze_compression(make):
    clean = make(replace(SPEC, video=STILL))
    c = clean.frames.astype(np.float64)
    dark = make(replace(SPEC, video=STILL, faults=family("low_light"))).frames.astype(np.float64)
    assert dark.mean() / c.mean() == pytest.approx(0.3, rel=0.05)
    resid = dark - 0.3 * c
    expect = math.sqrt(5.0**2 + 1.0 * 0.3 * c.mean())  # read noise + shot noise at the mean level
    assert resid.std() == pytest.approx(expect, rel=0.15)

    hazy = make(replace(SPEC, video=STILL, faults=family("haze"))).frames.astype(np.float64)
    assert hazy.std(axis=(1, 2)).mean() / c.std(axis=(1, 2)).mean() == pytest.approx(0.4, rel=0.03)
    veil = np.array([205.0, 200.0, 195.0])
    np.testing.assert_allclose(hazy.mean(axis=(0, 1, 2)), 0.4 * c.mean(axis=(0, 1, 2)) + 0.6 * veil, atol=0.6)

    def psnr(m: Made) -> float:
        dec = np.stack([f for _, _, f in iter_frames(m.dir / "video.mp4")]).astype(np.float64)
        return 10 * math.log10(255**2 / ((dec - m.frames) ** 2).mean())

    heavy = make(replace(SPEC, video=STILL, faults=family("compression")))
    assert np.array_equal(heavy.frames, clean.frames)
    assert psnr(heavy) < psnr(clean) - 10
    assert (heavy.dir / "video.mp4").stat().st_size < 0.3 * (clean.dir / "video.mp4").stat().st_size


# ------------------------------------------------------------------------------------------ the apps
def test_benchmark_plan_is_the_benchmark_split():
    from fwstab.apps.synthesize import clip_specs

    bench = compose_config("benchmark", [])
    mine = compose_config("synthesize", ["plan=benchmark"])
    for k in ("name", "seed", "splits", "categories", "imu_orientation"):
        assert mine[k] == bench.default_data[k], k
    synth_b = OmegaConf.to_container(bench.synth, resolve=True)
    synth_m = OmegaConf.to_container(mine.synth, resolve=True)
    assert synth_m.pop("faults") == {"family": "none"} and synth_m == synth_b
    data = OmegaConf.create({**OmegaConf.to_container(bench.default_data), "synth": synth_b})
    assert clip_specs(data) == clip_specs(mine)
    faulted = clip_specs(compose_config("synthesize", ["plan=benchmark", "synth/faults=clock"]))
    assert [(e, replace(s, faults=FaultsConfig())) for e, s in faulted] == clip_specs(mine)


def test_synthesize_app_writes_faulted_and_clean_datasets(tmp_path):
    from fwstab.apps.synthesize import synthesize

    base = ["splits={train: 1, val: 0, test: 0}", "synth.video.duration_s=0.5", "synth.video.fps=30"]
    clean = synthesize(compose_config("synthesize", [f"out={tmp_path}/c", *base]))
    none = synthesize(compose_config("synthesize", [f"out={tmp_path}/n", "synth/faults=none", *base]))
    assert (clean / "dataset.yaml").read_bytes() == (none / "dataset.yaml").read_bytes()
    assert "faults" not in yaml.safe_load((clean / "dataset.yaml").read_text())["config"]
    sat = synthesize(compose_config("synthesize", [f"out={tmp_path}/s", "synth/faults=saturation", *base]))
    index = yaml.safe_load((sat / "dataset.yaml").read_text())
    assert index["config"]["faults"]["family"] == "saturation"
    (clip,) = (sat / "clips").iterdir()
    assert read_fault_truth(clip).family == "saturation"

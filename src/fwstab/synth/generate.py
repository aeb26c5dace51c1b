"""Render synthetic FWStab-like clips and datasets with ground truth (SPEC 4).

A clip is deterministic from its seed: the rendered frames, the IMU log and the truth bit for bit; ``video.mp4``
up to libx264 itself, which with macroblock-tree rate control and adaptive quantisation on (the ``veryfast``
preset) reads memory it has not initialised, so a run now and then encodes a few frames a few levels apart
(``MALLOC_PERTURB_`` shows it; ``no-mbtree`` or ``aq-mode=0`` removes it, and changes every clip).

Frame ``i`` starts at ``i / fps``; row ``y`` is rendered with the true orientation at ``i / fps + y / H *
readout`` (rolling shutter), through the clip's lens model, from the scene. Written atomically in the SPEC layout::

    video.mp4, imu.csv (camera axes mapped back by ``imu_orientation``), frames.csv, meta.yaml
    gt/trajectory.npz   t (video clock, dense), q_true, q_intended, time_offset (t_video = t_imu + offset)
    gt/rows.npy         (N, H, 4) float32: true orientation of every row of every frame
    gt/info.yaml        seed, category, wing-beat frequency, amplitudes, IMU bias, offset (+ ``faults``: the
                        family, when the clip has any)
    gt/masks/NNNNNN.png foreground masks (only with moving objects)
    gt/faults.yaml, gt/faults.npz   injected sensor / video faults and their truth (only with faults; the layout
                        is in :mod:`fwstab.synth.faults`)

``meta.yaml`` has ``time_offset: 0`` (the offset is unknown to methods; sync estimates it). With a clock fault
``trajectory.npz``'s ``time_offset`` (and info's ``time_offset_s``) is the time map's constant term; the whole
map is in ``faults.npz``. With motion blur each frame averages renders over ``exposure`` centred on each row's
read time (``rows.npy`` keeps the orientation at the read time) and ``frames.csv`` states that exposure.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
import yaml

from fwstab.data.clip import ClipMeta, is_replaceable_clip, write_frames_csv, write_imu_csv, write_meta
from fwstab.data.dataset import SPLITS, ClipEntry, write_dataset_yaml
from fwstab.geometry.camera import CameraModel
from fwstab.geometry.quaternion import quat_to_matrix
from fwstab.geometry.rolling_shutter import row_times
from fwstab.imu.axes import orientation_matrix
from fwstab.imu.data import ImuData
from fwstab.io.atomic import atomic_dir
from fwstab.io.frames import FrameTimes
from fwstab.io.video import VideoWriter
from fwstab.synth import faults as fl
from fwstab.synth import imu_faults
from fwstab.synth.faults import FaultsConfig
from fwstab.synth.flight import CATEGORIES, FlightConfig, FlightModel
from fwstab.synth.foreground import Foreground, ForegroundConfig
from fwstab.synth.imu import ImuSynthConfig, synthesize_imu

GT_RATE_HZ = 2000.0


@dataclass(frozen=True)
class VideoConfig:
    width: int = 160
    height: int = 90
    fps: float = 60.0
    duration_s: float = 2.0
    readout_s: float = 0.01001
    exposure_s: float = 0.004
    pixel_noise: float = 1.5  # grey levels, 1 sigma
    crf: int = 16
    preset: str = "veryfast"


@dataclass(frozen=True)
class ClipSpec:
    """Everything that defines one synthetic clip."""

    category: str
    seed: int
    video: VideoConfig = field(default_factory=VideoConfig)
    flight: FlightConfig = field(default_factory=FlightConfig)
    imu: ImuSynthConfig = field(default_factory=ImuSynthConfig)
    foreground: ForegroundConfig = field(default_factory=ForegroundConfig)
    imu_orientation: str = "XYZ"
    faults: FaultsConfig = field(default_factory=FaultsConfig)


SceneFactory = Callable[[str, int, CameraModel], Any]


def _rays(camera: CameraModel) -> torch.Tensor:
    return camera.unproject(camera.pixel_grid(1, torch.float64)).to(torch.float32)  # (H, W, 3)


def generate_clip(
    out_dir: str | Path,
    spec: ClipSpec,
    camera: CameraModel,
    scene_factory: SceneFactory,
    overwrite: bool = False,
    progress: Callable[[int], None] | None = None,
) -> Path:
    """Render one clip into ``out_dir`` (atomically). ``camera`` is the lens at any resolution; it is
    scaled to ``spec.video``'s size (a footage scene substitutes its own pinhole)."""
    v, faults = spec.video, spec.faults
    rng = np.random.default_rng(spec.seed)
    n = int(round(v.duration_s * v.fps))
    flight = FlightModel(spec.category, spec.flight, rng, v.duration_s + 1.0)
    scene = scene_factory(spec.category, int(rng.integers(2**31)), camera.scaled(v.width, v.height))
    cam = scene.camera_for(camera.scaled(v.width, v.height))
    t_start = np.arange(n) / v.fps
    span = (0.0, float(t_start[-1] + v.readout_s))
    time_map = fl.draw_time_map_factory(faults.clock, spec.seed, span) if faults.clock.active else None
    extra = fl.fault_rng(spec.seed, "samples") if time_map is not None else None
    simu = synthesize_imu(flight, spec.imu, rng, span, time_map, extra)
    fg = Foreground(spec.foreground, rng, v.width, v.height) if spec.foreground.count > 0 else None
    noise_rng = np.random.default_rng(spec.seed + 1)
    rays = _rays(cam)
    H = v.height
    degraded = faults.video_active
    light_rng = fl.fault_rng(spec.seed, "low_light")
    reach = max(cam.fx, cam.fy, 0.5 * math.hypot(v.width, v.height))  # px per rad at the far edge, about
    subframes: list[int] = []
    exposure = faults.blur.exposure_s if faults.blur.active else v.exposure_s
    crf = faults.compression.crf if faults.compression.active else v.crf

    def render(i: int, shift: float, scene_too: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Frame ``i`` with every row ``shift`` seconds after its read time, and its foreground mask
        (``scene_too=False``: the mask alone, over a blank image)."""
        t_fg = float(t_start[i] + 0.5 * v.readout_s + shift)
        if scene_too:
            tr = row_times(t_start[i], H, v.readout_s) + shift
            R = quat_to_matrix(torch.as_tensor(flight.true(tr), dtype=torch.float32))  # (H, 3, 3)
            world = torch.bmm(rays, R.transpose(1, 2)).numpy()  # v_world = R v_cam, per row
            img = scene.render(world, t_fg)
        else:
            img = np.zeros((H, v.width, 3), np.uint8)
        mask = fg.composite(img, t_fg) if fg is not None else None
        return img, mask

    with atomic_dir(out_dir, overwrite=overwrite, replaceable=is_replaceable_clip) as tmp:
        gt = tmp / "gt"
        gt.mkdir()
        if fg is not None:
            (gt / "masks").mkdir()
        rows_mm = np.lib.format.open_memmap(gt / "rows.npy", mode="w+", dtype=np.float32, shape=(n, H, 4))
        with VideoWriter(tmp / "video.mp4", v.width, v.height, v.fps, crf=crf, preset=v.preset) as vw:
            for i in range(n):
                rows_mm[i] = flight.true(row_times(t_start[i], H, v.readout_s))
                if degraded:
                    img, mask = _degraded_frame(faults, i, render, flight, t_start, v, reach, subframes)
                else:
                    img, mask = render(i, 0.0)
                if mask is not None:
                    cv2.imwrite(str(gt / "masks" / f"{i:06d}.png"), mask.astype(np.uint8) * 255)
                noise = None
                if v.pixel_noise > 0:
                    noise = noise_rng.standard_normal(img.shape, dtype=np.float32) * np.float32(v.pixel_noise)
                if degraded:
                    img = fl.degrade_frame(faults, img, noise, light_rng)
                elif noise is not None:
                    img = cv2.add(img, noise, dtype=cv2.CV_8U)
                vw.write(img)
                if progress is not None:
                    progress(1)
        rows_mm.flush()
        del rows_mm
        # IMU in the IMU's own axes: camera = M imu  =>  imu = M^T camera
        M = orientation_matrix(spec.imu_orientation)
        imu = simu.imu
        if faults.any:
            faulted = imu_faults.apply_imu_faults(simu, faults, M, spec.seed, span, spec.imu.rate_hz)
            raw = faulted.imu
            tmap = time_map(simu.time_offset) if time_map is not None else fl.TimeMap(simu.time_offset)
            section, map_arrays = imu_faults.time_map_truth(tmap, imu.t, span)
            video_section = fl.video_truth(faults, subframes)
            events = {"time_map": section, **faulted.events, **({"video": video_section} if video_section else {})}
            fl.write_fault_truth(gt, faults, events, {**faulted.arrays, **map_arrays})
        else:
            raw = ImuData(imu.t, imu.gyro @ M, None if imu.accel is None else imu.accel @ M)
        write_imu_csv(tmp / "imu.csv", raw)
        write_frames_csv(
            tmp / "frames.csv",
            FrameTimes(t_start, np.full(n, exposure), np.full(n, v.readout_s)),
        )
        meta = ClipMeta(
            camera=cam,
            readout=v.readout_s,
            imu_orientation=spec.imu_orientation,
            time_offset=0.0,
            fps=v.fps,
            category=spec.category,
            source="fwstab.synthesize",
            licence="CC0-1.0",
            extra={"synthetic": True, "scene": type(scene).__name__},
        )
        write_meta(tmp / "meta.yaml", meta)
        t_gt = np.arange(span[0] - 0.25, span[1] + 0.25, 1.0 / GT_RATE_HZ)
        np.savez(
            gt / "trajectory.npz",
            t=t_gt,
            q_true=flight.true(t_gt),
            q_intended=flight.intended(t_gt),
            time_offset=np.float64(simu.time_offset),
        )
        info = {
            "seed": int(spec.seed),
            "category": spec.category,
            "flap_f0_hz": float(flight.f0),
            "flap_amplitude_deg": [float(math.degrees(a)) for a in flight.flap_amp[:, 0]],
            "time_offset_s": float(simu.time_offset),
            "gyro_bias": [float(b) for b in simu.gyro_bias],
            "gyro_scale": [float(s) for s in simu.gyro_scale],
            "gyro_noise": float(spec.imu.gyro_noise),
            "imu_rate_hz": float(spec.imu.rate_hz),
            "foreground_objects": int(spec.foreground.count),
            "scene": type(scene).__name__,
        }
        if faults.any:
            info["faults"] = faults.family
        (gt / "info.yaml").write_text(yaml.safe_dump(info, sort_keys=False))
    return Path(out_dir)


def _degraded_frame(faults: FaultsConfig, i, render, flight, t_start, v: VideoConfig, reach: float, subframes):
    """Frame ``i`` as float32 levels and its foreground mask at the rows' read times: with blur the mean of
    sub-exposure renders (their count from the camera's turn rate at mid-frame), else one render."""
    if not faults.blur.active:
        img, mask = render(i, 0.0)
        return img.astype(np.float32), mask
    mid = np.array([t_start[i] + 0.5 * v.readout_s])
    k = fl.blur_subframes(faults.blur, float(np.linalg.norm(flight.body_rate(mid)[0])), reach)
    subframes.append(k)
    acc = np.zeros((v.height, v.width, 3), np.float32)
    for shift in fl.blur_offsets(faults.blur, k):
        acc += render(i, float(shift))[0]
    return acc / np.float32(k), render(i, 0.0, scene_too=False)[1]


def plan_dataset(
    splits: dict[str, int], categories: list[str] | tuple[str, ...] = CATEGORIES, seed: int = 0
) -> list[tuple[ClipEntry, int]]:
    """Clip ids, splits, categories and per-clip seeds: categories cycle within each split so every split
    covers them evenly; ids are ``<split>-<k>-<category>``."""
    for c in categories:
        if c not in CATEGORIES:
            raise ValueError(f"unknown category {c!r} (known: {', '.join(CATEGORIES)})")
    plan = []
    for si, split in enumerate(s for s in SPLITS if s in splits):
        for k in range(int(splits[split])):
            cat = categories[k % len(categories)]
            clip_seed = int(np.random.SeedSequence([seed, si, k]).generate_state(1)[0])
            plan.append((ClipEntry(f"{split}-{k:03d}-{cat}", split, cat), clip_seed))
    unknown = set(splits) - set(SPLITS)
    if unknown:
        raise ValueError(f"unknown split(s) {sorted(unknown)} (use {', '.join(SPLITS)})")
    return plan


def write_dataset_index(root: Path, name: str, entries: list[ClipEntry], info: dict[str, Any]) -> None:
    write_dataset_yaml(root, name, entries, source="fwstab.synthesize", licence="CC0-1.0", **info)

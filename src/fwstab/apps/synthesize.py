r"""``fwstab synthesize``: write a synthetic FWStab-like dataset (SPEC 4).

Examples::

    fwstab synthesize out=data/synth-small
    fwstab synthesize out=data/synth-360p synth/video=medium splits.train=20
    fwstab synthesize out=data/karma synth/scene=footage \
        synth.scene.path=../shared/data/real/gopro-karma/karma.mp4 synth/foreground=objects
    fwstab synthesize plan=benchmark synth/faults=saturation \
        out=data/synth-faults-saturation name=synth-faults-saturation   # the benchmark's clips, faulted

``synth/faults`` (``conf/synth/faults/``, :mod:`fwstab.synth.faults`) injects sensor and video faults; ``none``
writes exactly the clean clips (and a clean dataset's index lists no ``faults``). ``plan`` (``conf/plan/``)
picks which clips: ``default`` (this file's sizes) or ``benchmark`` (the clips of ``fwstab benchmark``'s
embedded test split, seed for seed).
"""

from __future__ import annotations

import os
from pathlib import Path

from hydra.utils import instantiate
from joblib import Parallel, delayed
from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import hydra_app
from fwstab.config import to_dataclass
from fwstab.data.cache import clip_dir, clips_dir, dataset_file
from fwstab.errors import InputError
from fwstab.synth.faults import FaultsConfig
from fwstab.synth.flight import FlightConfig
from fwstab.synth.foreground import ForegroundConfig
from fwstab.synth.generate import ClipSpec, VideoConfig, generate_clip, plan_dataset, write_dataset_index
from fwstab.synth.imu import ImuSynthConfig
from fwstab.utils.progress import progress_bar


def clip_specs(cfg: DictConfig) -> list[tuple[object, ClipSpec]]:
    s = cfg.synth
    video = to_dataclass(VideoConfig, s.video, "synth.video")
    flight = to_dataclass(FlightConfig, s.flight, "synth.flight")
    imu = to_dataclass(ImuSynthConfig, s.imu, "synth.imu")
    fg = to_dataclass(ForegroundConfig, s.foreground, "synth.foreground")
    faults = to_dataclass(FaultsConfig, s.get("faults"), "synth.faults")
    try:
        plan = plan_dataset(OmegaConf.to_container(cfg.splits), list(cfg.categories), int(cfg.seed))
    except ValueError as err:
        raise InputError(None, str(err)) from None
    orient = str(cfg.imu_orientation)
    return [(e, ClipSpec(e.category, seed, video, flight, imu, fg, orient, faults)) for e, seed in plan]


def _one(root: Path, entry, spec: ClipSpec, camera_cfg, scene_cfg, overwrite: bool) -> str:
    camera = instantiate(camera_cfg)
    scene_factory = instantiate(scene_cfg)
    generate_clip(clip_dir(root, entry.id), spec, camera, scene_factory, overwrite=overwrite)
    return entry.id


def synthesize(cfg: DictConfig) -> Path:
    """Write the dataset described by ``cfg`` (see ``conf/synthesize.yaml``); returns its root."""
    root = Path(cfg.out)
    specs = clip_specs(cfg)
    if dataset_file(root).exists() and not cfg.overwrite:
        raise InputError(root, "dataset exists (pass overwrite=true to regenerate it)")
    camera = instantiate(cfg.synth.camera)
    clips_dir(root).mkdir(parents=True, exist_ok=True)
    total = sum(int(round(sp.video.duration_s * sp.video.fps)) for _, sp in specs)
    workers = int(cfg.workers) if int(cfg.workers) > 0 else (os.cpu_count() or 1)
    with progress_bar(f"synthesizing {len(specs)} clips -> {root}", total) as advance:
        if workers == 1:
            scene_factory = instantiate(cfg.synth.scene)
            for entry, spec in specs:
                generate_clip(clip_dir(root, entry.id), spec, camera, scene_factory, cfg.overwrite, advance)
        else:
            jobs = (
                delayed(_one)(root, e, sp, cfg.synth.camera, cfg.synth.scene, bool(cfg.overwrite)) for e, sp in specs
            )
            for _, (_, sp) in zip(Parallel(n_jobs=workers, return_as="generator")(jobs), specs, strict=True):
                advance(int(round(sp.video.duration_s * sp.video.fps)))
    synth = OmegaConf.to_container(cfg.synth, resolve=True)
    if not to_dataclass(FaultsConfig, synth.get("faults"), "synth.faults").any:
        synth.pop("faults", None)  # a clean dataset's index is the same with or without the faults group
    info = {"seed": int(cfg.seed), "config": synth}
    write_dataset_index(root, str(cfg.name), [e for e, _ in specs], info)
    print(f"wrote {len(specs)} clips to {root}")
    return root


def ensure_synthesized(dataset: DictConfig, synth: DictConfig) -> Path:
    """The dataset described by ``dataset`` (``out``, ``name``, ``seed``, ``splits``, ``categories``, ...: an
    app's ``default_data`` node) rendered with ``synth`` -- once: an existing one is returned as it is."""
    root = Path(dataset.out)
    if not dataset_file(root).exists():
        synthesize(
            OmegaConf.create(
                {
                    **OmegaConf.to_container(dataset, resolve=True),
                    "overwrite": False,
                    "synth": OmegaConf.to_container(synth, resolve=True),
                }
            )
        )
    return root


main = hydra_app("synthesize")(synthesize)


if __name__ == "__main__":
    main()

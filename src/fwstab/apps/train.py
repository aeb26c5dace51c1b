"""``fwstab train``: train the fusion network with the paper's multi-stage schedule.

Examples::

    fwstab train                                   # embedded default: synthesize + prepare + train
    fwstab train data=data/mine                    # a prepared (or preparable) dataset
    fwstab train +ablation=fc_head
    fwstab train -m +ablation=fc_head,concat_fusion,no_fg_removal,single_stage
    fwstab train ckpt_path=outputs/train/<run>/checkpoints/last.ckpt   # resume
    tensorboard --logdir outputs/train   (or the sweep folder under multirun/train)

Each run writes ``<run>/tb`` (TensorBoard: losses per term, lr, stage, validation metrics, trajectory plots,
sample frames, hparams with the ablation), ``<run>/checkpoints`` (``last.ckpt``, always current, and the newest
``checkpoints.keep`` per-epoch files ``epoch<e>-step<s>.ckpt``, each with the resolved config inside, loadable with
``torch.load(weights_only=True)``; a resumed run replays the uninterrupted one exactly) and ``<run>/metrics.yaml``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning as L
import yaml
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import hydra_app
from fwstab.apps.train_runs import hydra_overrides, record_sweep_job, run_name
from fwstab.config import to_dataclass
from fwstab.data.cache import clip_dir
from fwstab.errors import InputError
from fwstab.io.atomic import write_text_atomic
from fwstab.training.checkpoint import build_network, read_training_checkpoint
from fwstab.training.datamodule import LoaderConfig, WindowDataModule
from fwstab.training.module import LossConfig, StabModule
from fwstab.training.progress import TrainingBar
from fwstab.training.stages import EpochStartCheckpoint, Stage, StageCallback, StageSchedule
from fwstab.training.windows import WindowConfig


def ensure_dataset(cfg: DictConfig) -> tuple[Path, Path]:
    """The dataset root (synthesizing the embedded default when ``data`` is null) and its prepare cache
    (preparing whatever is not cached yet)."""
    from fwstab.apps.prepare import prepare_dataset
    from fwstab.apps.synthesize import ensure_synthesized

    root = ensure_synthesized(cfg.default_data, cfg.synth) if cfg.data is None else Path(cfg.data)
    return root, prepare_dataset(root, cfg.motion)


def faults_config(family: str) -> dict[str, Any]:
    """The ``conf/synth/faults/<family>.yaml`` option as a plain mapping (an unknown family: one line)."""
    from importlib.resources import files

    folder = files("fwstab.conf") / "synth" / "faults"
    known = sorted(p.name[: -len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml"))
    if family not in known:
        raise InputError(None, f"extra_data: unknown faults {family!r} (known: {', '.join(known)})")
    return yaml.safe_load((folder / f"{family}.yaml").read_text()) or {}


def ensure_extra(cfg: DictConfig) -> list[tuple[Path, Path]]:
    """``(root, prepare cache)`` of each ``extra_data`` entry: a dataset root, or a mapping over ``default_data``
    (``out``, ``name``, ``seed``, ``splits`` ... and ``faults: <family>``, optionally ``faults_off: [<family>,
    ...]``: those parts of a combined option left out) synthesized once with the run's synth settings and those
    faults; each prepared as the main one."""
    from fwstab.apps.prepare import prepare_dataset
    from fwstab.apps.synthesize import ensure_synthesized

    out = []
    for entry in cfg.get("extra_data") or []:
        if isinstance(entry, str):
            root = Path(entry)
        else:
            base = OmegaConf.to_container(cfg.default_data, resolve=True)  # categories, orientation, workers
            spec = {**base, **OmegaConf.to_container(entry, resolve=True)}
            synth = OmegaConf.to_container(cfg.synth, resolve=True)
            synth["faults"] = faults_config(str(spec.pop("faults", "none")))
            for name in spec.pop("faults_off", None) or []:  # e.g. mixed without its clock faults
                if synth["faults"].pop(str(name), None) is None:
                    raise InputError(None, f"extra_data: faults_off names {name!r}, not a family of that option")
            root = ensure_synthesized(OmegaConf.create(spec), OmegaConf.create(synth))
        out.append((root, prepare_dataset(root, cfg.motion)))
    return out


def schedule_from(cfg: DictConfig) -> StageSchedule:
    """The stage schedule of ``cfg.training.stages``, each stage's steps scaled by ``cfg.steps_scale``."""
    scale = float(cfg.get("steps_scale", 1.0))
    if not scale > 0:
        raise InputError(None, f"steps_scale must be positive, got {scale}")
    try:
        stages = [to_dataclass(Stage, s, "training.stages") for s in cfg.training.stages]
        if scale != 1.0:
            from dataclasses import replace

            stages = [replace(s, steps=max(1, round(s.steps * scale))) for s in stages]
        return StageSchedule(stages)
    except ValueError as err:
        raise InputError(None, f"training.stages: {err}") from None


def run_dir(cfg: DictConfig) -> Path:
    if cfg.get("out_dir"):
        return Path(cfg.out_dir)
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().runtime.output_dir)


def build_module(cfg: DictConfig) -> tuple[Path, WindowDataModule, StabModule]:
    """The dataset root (synthesized / prepared as needed), its windows and the module (network + losses,
    the resolved config as hyperparameters) that ``cfg`` describes."""
    root, cache = ensure_dataset(cfg)
    extra = ensure_extra(cfg)
    window = to_dataclass(WindowConfig, cfg.window, "window")
    loader = to_dataclass(LoaderConfig, cfg.loader, "loader")
    dm = WindowDataModule(root, cache, window, loader, extra)
    resolved = OmegaConf.to_container(cfg, resolve=True)
    net = build_network(resolved["model"])
    module = StabModule(net, dm.flow_camera, dm.frame_camera, to_dataclass(LossConfig, cfg.losses, "losses"), resolved)
    return root, dm, module


def train(cfg: DictConfig) -> dict[str, Any]:
    """Train as configured; returns the final validation (and test) metrics."""
    if cfg.ckpt_path:  # a truncated / foreign / weights-only file is one clear line, before any data is made or read
        read_training_checkpoint(str(cfg.ckpt_path))
    L.seed_everything(int(cfg.seed), workers=True, verbose=False)
    root, dm, module = build_module(cfg)
    out = run_dir(cfg)
    schedule = schedule_from(cfg)
    from lightning.pytorch.loggers import TensorBoardLogger

    name = str(cfg.tensorboard.name or run_name(hydra_overrides()))
    # <root>/<name>/<run folder's name>: a resumed run (same out_dir) continues its curves
    logger = TensorBoardLogger(str(cfg.tensorboard.root), name=name, version=out.name, default_hp_metric=False)
    trainer: L.Trainer = instantiate(
        cfg.trainer,
        max_steps=schedule.total_steps,
        callbacks=[
            StageCallback(schedule),
            EpochStartCheckpoint(out / "checkpoints", keep=cfg.checkpoints.keep),
            *([TrainingBar()] if cfg.trainer.get("enable_progress_bar", True) else []),
        ],
        logger=logger,
        default_root_dir=str(out),
    )
    hp = {
        "ablation": str(cfg.ablation),
        "fusion": cfg.model.fusion._target_.rsplit(".", 1)[-1],
        "head": cfg.model.head._target_.rsplit(".", 1)[-1],
        "clean_flow": bool(cfg.window.use_clean_flow),
        "stages": len(schedule.stages),
        "steps": schedule.total_steps,
        "window": int(cfg.window.length),
        "batch_size": int(cfg.loader.batch_size),
        "seed": int(cfg.seed),
    }
    start: dict[str, float] = {}
    if cfg.ckpt_path is None:
        # the untrained start (virtual = real) at step 0, so the curves show what training changed
        start = _floats(trainer.validate(module, datamodule=dm, verbose=False))
        keys = ("val/loss", "val/jitter_deg_s", "val/attenuation_db", "val/deviation_deg")
        logger.log_hyperparams(hp, {k: start[k] for k in keys if k in start})
    trainer.fit(module, datamodule=dm, ckpt_path=cfg.ckpt_path)
    metrics: dict[str, Any] = {"val": _floats(trainer.validate(module, datamodule=dm, verbose=False))}
    if start:
        metrics["val_untrained"] = start
    if cfg.test_after_fit and dm.split_ids["test"]:
        metrics["test"] = _floats(trainer.test(module, datamodule=dm, verbose=False))
    if cfg.clip_scores and trainer.is_global_zero:
        from fwstab.apps.final_eval import path_scores

        ckpt = out / "checkpoints" / "last.ckpt"
        for split in ("val", "test"):
            if dm.split_ids[split] and (split == "val" or cfg.test_after_fit):
                scores = path_scores(ckpt, root, list(dm.split_ids[split]))
                if scores:
                    metrics[f"clip_scores_{split}"] = scores
    if cfg.final_eval and trainer.is_global_zero and dm.split_ids["val"]:
        from fwstab.apps.final_eval import evaluate_clips

        fe = evaluate_clips(
            out / "checkpoints" / "last.ckpt", [clip_dir(root, c) for c in dm.split_ids["val"]], out / "final_eval"
        )
        metrics["final_eval"] = fe
        for k, v in fe["mean"].items():
            logger.experiment.add_scalar(f"final/{k}", v, trainer.global_step)
        logger.experiment.flush()
    if trainer.is_global_zero:
        write_text_atomic(out / "metrics.yaml", yaml.safe_dump(metrics, sort_keys=False))
        record_sweep_job(name, out, out / "metrics.yaml")
        _print_metrics(metrics, out)
        print(f"tensorboard: {logger.log_dir} (tensorboard --logdir {cfg.tensorboard.root})")
    return metrics


def _floats(results: list[dict[str, Any]]) -> dict[str, float]:
    return {k: float(v) for r in results for k, v in r.items()}


def _print_metrics(metrics: dict[str, Any], out: Path) -> None:
    from fwstab.apps.final_eval import format_path_scores

    for split, m in metrics.items():
        if split.startswith("clip_scores_"):
            print(format_path_scores(split[len("clip_scores_") :], m))
            continue
        if split == "final_eval":
            print("final (val clips, full resolution): " + ", ".join(f"{k} {v:.4g}" for k, v in m["mean"].items()))
            continue
        keys = ("loss", "jitter_input_deg_s", "jitter_deg_s", "attenuation_db", "deviation_deg")
        pre = split.split("_")[0]
        line = ", ".join(f"{k} {m[f'{pre}/{k}']:.4g}" for k in keys if f"{pre}/{k}" in m)
        print(f"{split}: {line}")
    print(f"run folder: {out}")


main = hydra_app("train")(train)

if __name__ == "__main__":
    main()

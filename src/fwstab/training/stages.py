"""Multi-stage training (SPEC 6, the paper): which losses are on, the learning rate and gradient clipping,
switched at iteration boundaries.

Default (the paper): stage 1 smoothness only, Adam lr 1e-3, 200 iterations; stage 2 adds distortion and
protrusion, lr 5e-4, gradient clipping; stage 3 all losses, lr 1e-4, 500 iterations (stage 2: 300).
The active stage is a pure function of the global step, so a resumed run continues exactly where it was.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import lightning as L

log = logging.getLogger(__name__)

LOSS_NAMES = ("smoothness", "distortion", "protrusion", "flow_consistency", "reconstruction")


@dataclass(frozen=True)
class Stage:
    name: str
    steps: int
    lr: float
    losses: tuple[str, ...]
    grad_clip: float | None = None

    def __post_init__(self) -> None:
        unknown = set(self.losses) - set(LOSS_NAMES)
        if unknown:
            raise ValueError(f"stage {self.name!r}: unknown loss(es) {sorted(unknown)} (known: {LOSS_NAMES})")
        if self.steps <= 0:
            raise ValueError(f"stage {self.name!r}: steps must be positive")


class StageSchedule:
    def __init__(self, stages: list[Stage]) -> None:
        if not stages:
            raise ValueError("at least one training stage is needed")
        self.stages = list(stages)
        self.bounds = []
        total = 0
        for s in self.stages:
            total += s.steps
            self.bounds.append(total)

    @property
    def total_steps(self) -> int:
        return self.bounds[-1]

    def index_at(self, step: int) -> int:
        for i, b in enumerate(self.bounds):
            if step < b:
                return i
        return len(self.stages) - 1

    def at(self, step: int) -> Stage:
        return self.stages[self.index_at(step)]


class StageCallback(L.Callback):
    """Applies the stage of the current global step before each batch: learning rate of every param group,
    the module's active losses and gradient clipping; logs ``stage`` and prints each switch."""

    def __init__(self, schedule: StageSchedule) -> None:
        self.schedule = schedule
        self._last: int | None = None

    def on_train_batch_start(self, trainer: L.Trainer, pl_module: L.LightningModule, batch, batch_idx: int) -> None:
        i = self.schedule.index_at(trainer.global_step)
        stage = self.schedule.stages[i]
        for opt in trainer.optimizers:
            for g in opt.param_groups:
                g["lr"] = stage.lr
        pl_module.active_losses = stage.losses
        pl_module.grad_clip = stage.grad_clip
        if i != self._last:
            if trainer.is_global_zero:
                log.info(
                    f"[stage {i + 1}/{len(self.schedule.stages)}] {stage.name} from step {trainer.global_step}: "
                    f"losses {', '.join(stage.losses)}, lr {stage.lr:g}, grad clip {stage.grad_clip}"
                )
            self._last = i
        exp = getattr(trainer.logger, "experiment", None)
        if exp is not None and hasattr(exp, "add_scalar") and trainer.is_global_zero:
            every = max(1, int(trainer.log_every_n_steps or 1))
            if trainer.global_step % every == 0:
                exp.add_scalar("stage", float(i + 1), trainer.global_step)


class EpochStartCheckpoint(L.Callback):
    """Checkpoints at the start of every epoch after the first (before its first batch) and at the end of
    training, all with the resolved config. ``last.ckpt`` is rewritten each time (atomically: a temporary file
    renamed over it), so it is always a complete, current checkpoint to resume from, also after a kill; the
    per-epoch files ``epoch<e>-step<s>.ckpt`` (no ``=``: they need no quoting on a Hydra command line) are kept
    for the newest ``keep`` epochs only (``keep <= 0``: none; None: all). With the DataModule's step-derived
    shuffling, resuming from any of them replays exactly what the uninterrupted run did."""

    def __init__(self, dirpath, keep: int | None = 3) -> None:
        from pathlib import Path

        self.dir = Path(dirpath)
        self.keep = keep

    def _save(self, trainer: L.Trainer, name: str) -> None:
        import os

        from fwstab.io.atomic import remove_stale

        target = self.dir / name
        remove_stale(target, is_dir=False)  # a killed run's .last.tmp-<pid>.ckpt
        tmp = self.dir / f".{target.stem}.tmp-{os.getpid()}{target.suffix}"
        trainer.save_checkpoint(tmp, weights_only=False)
        if trainer.is_global_zero:
            os.replace(tmp, self.dir / name)

    def epoch_files(self) -> list:
        """The per-epoch checkpoints, oldest first."""
        return sorted(self.dir.glob("epoch*-step*.ckpt"), key=lambda p: int(p.stem.rsplit("step", 1)[1]))

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.current_epoch > 0 and trainer.global_step > 0:
            if self.keep is None or self.keep > 0:
                self._save(trainer, f"epoch{trainer.current_epoch:04d}-step{trainer.global_step:06d}.ckpt")
            self._save(trainer, "last.ckpt")
            if self.keep is not None and trainer.is_global_zero:
                old = self.epoch_files()
                for p in old[: max(0, len(old) - self.keep)]:
                    p.unlink(missing_ok=True)

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self._save(trainer, "last.ckpt")

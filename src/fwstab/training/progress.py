"""The training progress bar: Lightning's rich bar, told what the stage schedule runs.

The schedule sets ``max_steps`` and leaves the epochs unbounded (``max_epochs=-1``), so Lightning's own bar reads
``Epoch 6/-2``; :class:`TrainingBar` shows the epoch alone and the step against the schedule's total
(``step 120/300``), without the logger's version number (the run folder's name, which tells a user nothing there).
"""

from __future__ import annotations

from typing import Any

from lightning.pytorch.callbacks import RichProgressBar


class TrainingBar(RichProgressBar):
    def _get_train_description(self, current_epoch: int) -> str:
        return f"Epoch {current_epoch}"

    def get_metrics(self, trainer: Any, pl_module: Any) -> dict[str, Any]:
        items = dict(super().get_metrics(trainer, pl_module))
        items.pop("v_num", None)
        if trainer.max_steps and trainer.max_steps > 0:
            items = {"step": f"{trainer.global_step}/{trainer.max_steps}", **items}
        return items

"""Shipped network weights: ``full.ckpt``, the offline ``full`` model that ``method=model`` uses
when no ``method.checkpoint`` is given, and ``full.yaml`` beside it (the exact command, commit and data seed
that produced it). The file holds only the network's state dict and its run config (no optimizer state,
loadable with ``torch.load(weights_only=True)``); ``make train-full`` rebuilds it."""

from __future__ import annotations

from pathlib import Path

from fwstab.errors import InputError

WEIGHTS_DIR = Path(__file__).resolve().parent
DEFAULT_NAME = "full"


def shipped_checkpoint(name: str = DEFAULT_NAME) -> Path:
    """The path of the shipped weights ``name`` (``full``); one error line when they are absent."""
    path = WEIGHTS_DIR / f"{name}.ckpt"
    if not path.is_file():
        raise InputError(
            path, "no shipped weights here (rebuild them with `make train-full`, or pass method.checkpoint=...)"
        )
    return path

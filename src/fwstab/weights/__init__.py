"""Shipped network weights: ``full.ckpt``, the offline ``full`` model that ``method=model`` uses when no
``method.checkpoint`` is given, and ``online.ckpt``, the online variant (``+variant=online``: at most 3 frames of
flow / IMU look-ahead) that ``fwstab live method=model`` uses; each with a YAML beside it (the exact command,
commit and data seed that produced it). A file holds only the network's state dict and its run config (no
optimizer state, loadable with ``torch.load(weights_only=True)``); ``make train-full`` / ``make train-online``
rebuild them."""

from __future__ import annotations

from pathlib import Path

from fwstab.errors import InputError

WEIGHTS_DIR = Path(__file__).resolve().parent
DEFAULT_NAME = "full"
ONLINE_NAME = "online"


def shipped_checkpoint(name: str = DEFAULT_NAME) -> Path:
    """The path of the shipped weights ``name`` (``full``, ``online``); one error line when they are absent."""
    path = WEIGHTS_DIR / f"{name}.ckpt"
    if not path.is_file():
        raise InputError(
            path, f"no shipped weights here (rebuild them with `make train-{name}`, or pass method.checkpoint=...)"
        )
    return path

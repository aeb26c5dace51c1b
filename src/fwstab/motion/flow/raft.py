"""RAFT optical flow (:mod:`fwstab.motion.flow.raft_net`) as a flow backend, from a user-supplied checkpoint.

A learned flow backend for users who have weights (SPEC 5.3: the paper used SEA-RAFT, a RAFT refinement;
no weights are bundled or downloaded here). A checkpoint made elsewhere with::

    import torch, torchvision
    m = torchvision.models.optical_flow.raft_large(weights="DEFAULT")
    torch.save(m.state_dict(), "raft_large.pth")

loads here without torchvision (``torch.load(..., weights_only=True)``: no code is unpickled).

Input handling (as torchvision's ``OpticalFlow`` preset): grayscale replicated to 3 channels, scaled to
``[-1, 1]`` (``2 * x / 255 - 1``); padded by edge replication to a multiple of 8 (split evenly between the
two sides) and the flow cropped back. Memory grows as ``(H W / 64)^2`` (the float32 correlation volume:
about 16 MB at 480x270, 4 GB at 1080p), so the backend refuses inputs whose volume would exceed
``max_corr_gb``.

Checkpoint formats: a plain state dict (torchvision's; ``module.`` prefixes from DataParallel are stripped;
``variant: auto`` picks large when ``mask_predictor.*`` keys are present, else small), or fwstab's own
``{"arch": {...}, "state_dict": {...}}`` written by :func:`save_checkpoint` (any :class:`RaftArch`).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from fwstab.errors import InputError
from fwstab.motion.flow.base import FlowBackend
from fwstab.motion.flow.raft_net import ARCHS, RAFT, RaftArch

__all__ = ["ARCHS", "HOW_TO_GET", "RAFT", "RaftArch", "RaftFlow", "load_checkpoint", "save_checkpoint"]

HOW_TO_GET = (
    "pass a local RAFT state-dict file as motion.flow.checkpoint=<path> (for example, where torchvision is "
    "installed: torch.save(torchvision.models.optical_flow.raft_large(weights='DEFAULT').state_dict(), "
    "'raft_large.pth'))"
)


# ----------------------------------------------------------------------------------------- checkpoints
def save_checkpoint(model: RAFT, path: str | Path) -> Path:
    """Write fwstab's checkpoint format ``{"arch": ..., "state_dict": ...}`` (loadable with weights_only)."""
    p = Path(path)
    torch.save({"arch": model.arch.to_dict(), "state_dict": model.state_dict()}, p)
    return p


def _file_sha256(p: Path) -> str:
    h = hashlib.sha256()
    with p.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _few(keys: Sequence[str], n: int = 5) -> str:
    ks = sorted(keys)
    more = f" ... ({len(ks)} in all)" if len(ks) > n else ""
    return ", ".join(ks[:n]) + more


def load_checkpoint(path: str | Path | None, variant: str = "auto") -> tuple[RAFT, str]:
    """Load a RAFT model from a local checkpoint (``weights_only=True``); returns ``(model, variant)`` with
    variant ``large`` | ``small`` | ``custom`` (fwstab format with a non-standard arch).

    Raises :class:`InputError` when the path is missing, the file is not a weights-only checkpoint, or its
    keys / shapes do not match the architecture (naming a few missing and unexpected keys)."""
    if path is None or str(path).strip() == "":
        raise InputError(None, f"no RAFT checkpoint bundled with fwstab: {HOW_TO_GET}")
    p = Path(path).expanduser()
    if not p.is_file():
        raise InputError(p, f"RAFT checkpoint not found (no RAFT checkpoint bundled with fwstab: {HOW_TO_GET})")
    variant = str(variant).lower()
    if variant not in ("auto", *ARCHS):
        raise ValueError(f"unknown RAFT variant {variant!r} (known: auto, {', '.join(ARCHS)})")
    try:
        obj = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as err:
        raise InputError(p, f"not a weights-only torch checkpoint ({type(err).__name__}: {err})") from None
    arch_d = None
    if isinstance(obj, Mapping) and isinstance(obj.get("state_dict"), Mapping):
        arch_d = obj.get("arch")
        obj = obj["state_dict"]
    elif isinstance(obj, Mapping) and isinstance(obj.get("model"), Mapping):
        obj = obj["model"]
    if not isinstance(obj, Mapping) or not all(isinstance(v, Tensor) for v in obj.values()):
        raise InputError(p, "not a RAFT state dict (expected a mapping of parameter names to tensors)")
    sd = {(k[len("module.") :] if k.startswith("module.") else k): v for k, v in obj.items()}

    if variant != "auto":
        arch, name = ARCHS[variant], variant
    elif isinstance(arch_d, Mapping):
        try:
            arch = RaftArch.from_dict(arch_d)
        except (TypeError, ValueError) as err:
            raise InputError(p, f"bad RAFT arch in checkpoint: {err}") from None
        name = next((k for k, a in ARCHS.items() if a == arch), "custom")
    else:
        name = "large" if any(k.startswith("mask_predictor.") for k in sd) else "small"
        arch = ARCHS[name]
    model = RAFT(arch)
    want = model.state_dict()
    missing = [k for k in want if k not in sd]
    unexpected = [k for k in sd if k not in want]
    if missing or unexpected:
        parts = []
        if missing:
            parts.append(f"missing keys: {_few(missing)}")
        if unexpected:
            parts.append(f"unexpected keys: {_few(unexpected)}")
        raise InputError(p, f"checkpoint does not match RAFT-{name} ({'; '.join(parts)})")
    bad = [f"{k} {tuple(sd[k].shape)} != {tuple(v.shape)}" for k, v in want.items() if sd[k].shape != v.shape]
    if bad:
        raise InputError(p, f"checkpoint does not match RAFT-{name}: wrong shapes: {_few(bad, 3)}")
    model.load_state_dict(sd, strict=True)
    return model.eval(), name


# ----------------------------------------------------------------------------------------- backend
def _resolve_device(device: str) -> torch.device:
    d = str(device).lower()
    if d == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if d.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"RAFT device {device!r} requested but CUDA is not available (use cpu or auto)")
    return torch.device(d)


class RaftFlow(FlowBackend):
    """RAFT-family learned flow from a user-supplied local checkpoint.

    Args:
        checkpoint: path of the checkpoint (required; none is bundled).
        variant: ``auto`` (from the keys / the fwstab arch record) | ``large`` | ``small``.
        iterations: recurrent refinement iterations (torchvision's default 12; more = slower, finer).
        device: ``cpu`` | ``cuda`` | ``cuda:N`` | ``auto`` (cuda when available). Not part of the cache key.
        max_corr_gb: refuse inputs whose all-pairs correlation volume would exceed this (GB, float32).
    """

    name = "raft"
    version = 1

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        variant: str = "auto",
        iterations: int = 12,
        device: str = "cpu",
        max_corr_gb: float = 4.0,
    ) -> None:
        if int(iterations) < 1:
            raise ValueError(f"RAFT iterations must be >= 1, got {iterations}")
        self.iterations = int(iterations)
        self.max_corr_gb = float(max_corr_gb)
        self.device = _resolve_device(device)
        self.model, self.variant = load_checkpoint(checkpoint, variant)
        self.model.to(self.device)
        self.checkpoint = Path(checkpoint).expanduser()  # type: ignore[arg-type]
        self._sha = _file_sha256(self.checkpoint)

    def params(self) -> dict[str, Any]:
        return {
            "variant": self.variant,
            "arch": self.model.arch.to_dict(),
            "iterations": self.iterations,
            "checkpoint_sha256": self._sha,
            "input": "gray->3ch, 2x/255-1, replicate-pad to 8",
        }

    def cache_key(self) -> dict[str, Any]:
        return {**super().cache_key(), "torch": torch.__version__.split("+")[0]}

    def __repr__(self) -> str:
        return f"RaftFlow(checkpoint={str(self.checkpoint)!r}, variant={self.variant!r}, iterations={self.iterations})"

    @torch.inference_mode()
    def _compute(self, prev: np.ndarray, nxt: np.ndarray) -> np.ndarray:
        H, W = prev.shape
        Hp, Wp = -(-H // 8) * 8, -(-W // 8) * 8
        gb = (Hp * Wp / 64) ** 2 * 4 / 1e9
        if gb > self.max_corr_gb:
            raise ValueError(
                f"RAFT at {W}x{H} needs a {gb:.1f} GB correlation volume (max_corr_gb={self.max_corr_gb}); "
                "use a smaller working resolution"
            )
        pt, pl = (Hp - H) // 2, (Wp - W) // 2
        pads = (pl, Wp - W - pl, pt, Hp - H - pt)

        def prep(img: np.ndarray) -> Tensor:
            t = torch.from_numpy(img).to(self.device, torch.float32)[None, None] * (2.0 / 255.0) - 1.0
            t = F.pad(t, pads, mode="replicate") if any(pads) else t
            return t.expand(1, 3, Hp, Wp)

        flow = self.model(prep(prev), prep(nxt), self.iterations)[0, :, pt : pt + H, pl : pl + W]
        return flow.float().cpu().numpy()

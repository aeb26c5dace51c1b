"""Building the network from its config, and loading trained weights for inference.

A checkpoint written by ``fwstab.train`` carries the resolved run config (``hyper_parameters``) next to the
weights, so :func:`load_network` rebuilds exactly the trained architecture. Loading uses
``torch.load(weights_only=True)``: no pickled code runs.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from fwstab.config import build_component
from fwstab.errors import InputError
from fwstab.models.network import StabNet

MODEL_PARTS = ("flow_encoder", "imu_encoder", "fusion", "head")
PARTIAL = ("fusion", "head")  # completed by StabNet (dims); conf/model stores them as _partial_: true


def build_network(model_cfg: Any, path: str | os.PathLike[str] | None = None) -> StabNet:
    """``StabNet`` from the ``model`` config node (flow_encoder, imu_encoder, fusion, head, dim; optional
    ``prior`` and ``inputs.real_path`` / ``inputs.path_scale``, absent in older checkpoints = the paper's).

    The node may come from a checkpoint (``path``): it is treated as data, never as code. Each part is built
    by :func:`fwstab.config.build_component` (only ``torch.nn.Module`` classes defined in ``fwstab.models``,
    plain-data arguments), the scalars are type-checked; anything else is refused before anything is called."""
    if isinstance(model_cfg, DictConfig):
        model_cfg = OmegaConf.to_container(model_cfg, resolve=True)
    if not isinstance(model_cfg, dict):
        raise InputError(path, "model: the stored config must be a mapping")
    missing = [k for k in (*MODEL_PARTS, "dim") if k not in model_cfg]
    if missing:
        raise InputError(path, f"model: missing {missing}")
    parts = [
        build_component(model_cfg[k], ("fwstab.models",), f"model.{k}", path, torch.nn.Module, partial=k in PARTIAL)
        for k in MODEL_PARTS
    ]
    inputs = model_cfg.get("inputs") or {}
    prior = str(model_cfg.get("prior", "none") or "none")
    bank = model_cfg.get("bank") or ()
    try:
        if not isinstance(inputs, dict) or not isinstance(bank, (list, tuple)):
            raise TypeError("inputs must be a mapping and bank a list")
        dim, real_path, path_scale = (
            int(model_cfg["dim"]),
            bool(inputs.get("real_path", False)),
            float(inputs.get("path_scale", 4.0)),
        )
        per_axis = model_cfg.get("bank_per_axis", False)
        correction = model_cfg.get("correction", False)
        repaired, vision = inputs.get("repaired", False), inputs.get("vision", False)
        flags = (("bank_per_axis", per_axis), ("correction", correction), ("inputs.repaired", repaired))
        for key, v in (*flags, ("inputs.vision", vision)):
            if not isinstance(v, bool):
                raise TypeError(f"{key} must be a bool, got {v!r}")
        return StabNet(
            *parts,
            dim=dim,
            prior=prior,
            real_path=real_path,
            path_scale=path_scale,
            bank=len(bank),
            bank_per_axis=per_axis,
            repaired_input=repaired,
            vision_input=vision,
            vision_scale=float(inputs.get("vision_scale", 0.5)),
            correction=correction,
            correction_max_deg=float(model_cfg.get("correction_max_deg", 3.0)),
        )
    except (TypeError, ValueError, KeyError) as err:
        raise InputError(path, f"model: {err}") from None


def _clipped(text: str, limit: int = 160) -> str:
    """``text`` on one line, cut at a word boundary within ``limit`` characters (with an ellipsis)."""
    text = " ".join(str(text).split())
    if len(text) <= limit:
        return text
    return text[:limit].rsplit(" ", 1)[0].rstrip(",;:") + " ..."


def read_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    path = Path(path)
    if path.is_dir():
        raise InputError(path, "is a folder, not a checkpoint file (e.g. <run>/checkpoints/last.ckpt)")
    if not path.is_file():
        raise InputError(path, "checkpoint not found")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for truncated / foreign files
        raise InputError(
            path, f"corrupt or unreadable checkpoint ({err.__class__.__name__}: {_clipped(str(err))})"
        ) from None
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt or "hyper_parameters" not in ckpt:
        raise InputError(path, "not a fwstab checkpoint (no state_dict / hyper_parameters)")
    return ckpt


def read_training_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """:func:`read_checkpoint` of a file training can resume from (Lightning's full checkpoint: optimizer and
    loop states); a weights-only file (the shipped weights, an export) is one line saying what to do instead."""
    ckpt = read_checkpoint(path)
    if "pytorch-lightning_version" not in ckpt or "optimizer_states" not in ckpt:
        raise InputError(
            path,
            "holds network weights only (an exported or shipped model), not a training state: stabilize with "
            "it through method.checkpoint=<file>, or resume from a training checkpoint (<run>/checkpoints/last.ckpt)",
        )
    return ckpt


def load_network(path: str | os.PathLike[str]) -> tuple[StabNet, dict[str, Any]]:
    """The trained network (eval mode) and the run config stored in the checkpoint."""
    return _network_from(read_checkpoint(path), path)


def _network_from(ckpt: dict[str, Any], path: str | os.PathLike[str]) -> tuple[StabNet, dict[str, Any]]:
    cfg = ckpt["hyper_parameters"]
    if not isinstance(cfg, dict) or not isinstance(cfg.get("model"), dict):
        raise InputError(path, "not a fwstab checkpoint (hyper_parameters has no model)")
    net = build_network(cfg["model"], path)
    state = {k[len("net.") :]: v for k, v in ckpt["state_dict"].items() if k.startswith("net.")}
    try:
        net.load_state_dict(state)
    except RuntimeError as err:
        raise InputError(path, f"weights do not match the stored architecture ({str(err).splitlines()[0]})") from None
    return net.eval(), cfg


def export_weights(
    src: str | os.PathLike[str], dst: str | os.PathLike[str], provenance: dict[str, Any] | None = None
) -> tuple[Path, dict[str, Any]]:
    """Write the network of the training checkpoint ``src`` as a weights-only file ``dst`` (atomically):
    ``{"state_dict": net.*, "hyper_parameters": run config, "provenance": ...}``, no optimizer or trainer
    state, readable by :func:`load_network` (and ``torch.load(weights_only=True)``). ``provenance`` gets
    ``run``: the run's data, default_data, seed, steps_scale and ablation from its config."""
    from fwstab.io.atomic import atomic_file
    from fwstab.io.safety import check_not_inputs

    check_not_inputs([dst, Path(dst).with_suffix(".yaml")], [src])
    ckpt = read_checkpoint(src)
    _network_from(ckpt, src)  # refuses a checkpoint whose weights do not fit its architecture
    run = ckpt["hyper_parameters"]
    prov = dict(provenance or {})
    prov["run"] = {k: run[k] for k in ("data", "default_data", "seed", "steps_scale", "ablation") if k in run}
    slim = {
        "state_dict": {k: v.detach().clone() for k, v in ckpt["state_dict"].items() if k.startswith("net.")},
        "hyper_parameters": run,
        "provenance": prov,
    }
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(dst) as tmp:
        torch.save(slim, tmp)
    return dst, prov

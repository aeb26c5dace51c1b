"""``fwstab export-weights ckpt=<run>/checkpoints/last.ckpt [out=src/fwstab/weights/full.ckpt]``:
the trained network of a checkpoint as a small weights-only file (no optimizer state), with a YAML beside it
recording where it came from (``provenance.*`` given on the command line, e.g. the command and commit, and
the run's data, data seed, seed and steps_scale read from the checkpoint). ``make train-full``
uses it to rebuild the shipped weights."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import hydra_app
from fwstab.io.atomic import atomic_file
from fwstab.training.checkpoint import export_weights as _export


def export_weights(cfg: DictConfig) -> Path:
    out, prov = _export(cfg.ckpt, cfg.out, OmegaConf.to_container(cfg.provenance, resolve=True) or {})
    side = out.with_suffix(".yaml")
    with atomic_file(side) as tmp:
        tmp.write_text(OmegaConf.to_yaml(OmegaConf.create({"file": out.name, "source": str(cfg.ckpt), **prov})))
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB) and {side}")
    return out


main = hydra_app("export_weights")(export_weights)

if __name__ == "__main__":
    main()

"""Would the training objective choose the right amount of smoothing per clip? For every val clip of
data/synth-v5 and plain3d time constants tau: the mean training loss (all five terms, default weights) over the
clip's windows, and the clip-level ground-truth attenuation of that path. Prints, per clip, the tau the loss
prefers and the tau the ground truth prefers.

    PYTHONPATH=src python reports/diagnosis-12/tau_probe.py [train overrides, e.g. losses.beta0_deg=9]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_module

from fwstab.config import to_dataclass
from fwstab.data.dataset import Dataset
from fwstab.training.windows import ClipWindows, WindowConfig, prior_path
from fwstab.geometry.quaternion import quat_conj, quat_mul
from fwstab.metrics.evaluate import ground_truth_metrics
from fwstab.motion.prepare import PreparedClip
from fwstab.training.datamodule import LoaderConfig, WindowDataModule
from fwstab.training.module import LossConfig, StabModule
from fwstab.training.stages import LOSS_NAMES

torch.set_num_threads(1)
TAUS = (0.05, 0.1, 0.25, 0.5, 1.0)


def main() -> None:
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose("train", overrides=sys.argv[1:])  # e.g. losses.beta0_deg=9
    root = Path("data/synth-v5")
    cache = sorted((root / "cache").glob("prepare-*"))[0]
    wcfg = to_dataclass(WindowConfig, cfg.window, "w")
    dm = WindowDataModule(root, cache, wcfg, to_dataclass(LoaderConfig, cfg.loader, "l"))
    module = StabModule(None, dm.flow_camera, dm.frame_camera, to_dataclass(LossConfig, cfg.losses, "losses"))
    ds = Dataset.load(root)
    T = wcfg.length
    print("| clip | " + " | ".join(f"tau {t}: loss / dB" for t in TAUS) + " | loss picks | GT picks |")
    print("|---|" + "---|" * (len(TAUS) + 2))
    for cid in ds.ids("val"):
        clip = ds.clip(cid)
        cw = ClipWindows(clip, PreparedClip(cache / cid), wcfg)
        mid = wcfg.rows // 2
        ft = clip.frame_times().t_start
        H = clip.camera.height
        t = ft + np.linspace(0, H - 1, wcfg.rows)[mid] / H * clip.meta.readout
        q = cw.q_rows[:, mid]
        res = []
        for tau in TAUS:
            p = prior_path("plain3d", t, q, tau)
            g = ground_truth_metrics(clip, {"t": t, "q_virtual": p, "q_real": q})["attenuation_db"]
            tot = []
            with torch.no_grad():
                for s in cw.starts:
                    b = {k: v[None] for k, v in cw.window(s).items()}
                    ref_inv = quat_conj(torch.as_tensor(q[s]))
                    v = quat_mul(ref_inv, torch.as_tensor(p[s : s + T])).float()[None]
                    tot.append(float(module._total(module.compute_losses(b, v, LOSS_NAMES))))
            res.append((float(np.mean(tot)), g))
        lp = TAUS[int(np.argmin([r[0] for r in res]))]
        gp = TAUS[int(np.argmax([r[1] for r in res]))]
        print(f"| {cid} | " + " | ".join(f"{a:.5f} / {b:.1f}" for a, b in res) + f" | {lp} | {gp} |")


if __name__ == "__main__":
    main()

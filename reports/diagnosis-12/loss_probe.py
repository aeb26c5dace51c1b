"""Does the training objective rank paths like the ground truth does? The five losses (as in training: the
run's loss config, every val window, LOSS_NAMES all on, default weights) of candidate virtual paths on the val
windows of data/synth-train:

- none (v = r), plain3d, gyroflow_default (whole clip, sliced), the intended path mapped into the gyro world
  (``r_t ⊗ q_true_t^-1 ⊗ q_int_t``: what a perfect stabilizer renders), and each given checkpoint's output.

Also the window-level GT jitter / attenuation against that aligned intended path.

    PYTHONPATH=src python reports/diagnosis-12/loss_probe.py [NAME=ckpt ...]
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_module

from fwstab.config import to_dataclass
from fwstab.training.windows import WindowConfig, prior_path
from fwstab.geometry.quaternion import quat_conj, quat_mul
from fwstab.losses import distortion_angle, distortion_loss, smoothness_terms
from fwstab.metrics.ground_truth import attenuation_db, jitter_deg_s
from fwstab.training.datamodule import LoaderConfig, WindowDataModule
from fwstab.training.module import LossConfig, StabModule
from fwstab.training.stages import LOSS_NAMES

torch.set_num_threads(1)


def main() -> None:
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose("train")
    root = Path("data/synth-train")
    cache = sorted((root / "cache").glob("prepare-*"))[0]
    dm = WindowDataModule(
        root, cache, to_dataclass(WindowConfig, cfg.window, "w"), to_dataclass(LoaderConfig, cfg.loader, "l")
    )
    ds = dm.dataset(os.environ.get("SPLIT", "val"))
    losses = to_dataclass(LossConfig, cfg.losses, "losses")
    module = StabModule(None, dm.flow_camera, dm.frame_camera, losses)
    # per clip: extra absolute paths (N, 4) in the gyro world
    extra = {}
    for ci, cw in enumerate(ds.clips):
        mid = cw.cfg.rows // 2
        ft = cw.clip.frame_times().t_start
        H = cw.clip.camera.height
        t = ft + np.linspace(0, H - 1, cw.cfg.rows)[mid] / H * cw.clip.meta.readout
        q = cw.q_rows[:, mid]
        gt = cw.clip.gt()
        q_true = torch.as_tensor(gt.true_track().at(t, extrapolate=True))
        q_int = torch.as_tensor(gt.intended_track().at(t, extrapolate=True))
        aligned = quat_mul(torch.as_tensor(q), quat_mul(quat_conj(q_true), q_int)).numpy()
        extra[ci] = {
            "plain3d": prior_path("plain3d", t, q),
            "gyroflow_default": prior_path("gyroflow", t, q),
            "intended (oracle)": aligned,
        }
    nets = {}
    for spec in sys.argv[1:]:
        name, path = spec.split("=", 1)
        from fwstab.training.checkpoint import load_network

        net, ncfg = load_network(path)
        nets[name] = (net, ncfg)
    acc: dict[str, dict[str, list[float]]] = {}
    T = cfg.window.length
    with torch.no_grad():
        for i in range(len(ds)):
            ci, s = ds.index[i]
            cw = ds.clips[ci]
            b = {k: v[None] for k, v in ds[i].items()}
            ref_inv = quat_conj(torch.as_tensor(cw.q_rows[s, cw.cfg.rows // 2]))
            rel = lambda a: quat_mul(ref_inv, torch.as_tensor(a[s : s + T])).float()[None]  # noqa: E731, B023
            q_int = rel(extra[ci]["intended (oracle)"])
            cands = {"none (real path)": b["r"][:, :T]}
            cands.update({k: rel(v) for k, v in extra[ci].items()})
            for name, (net, ncfg) in nets.items():
                module.net = net
                wcfg = to_dataclass(WindowConfig, ncfg["window"], "w")
                bb = b if wcfg.prior == "none" else {k: v[None] for k, v in _window(cw, s, wcfg).items()}
                cands[name] = module(bb)
            for name, v in cands.items():
                terms = module.compute_losses(b, v, LOSS_NAMES)
                tot = module._total(terms)
                c0, c1 = smoothness_terms(v)
                theta = distortion_angle(v, b["r"][:, :T])
                terms["C0"], terms["C1"] = c0, c1
                for k in (8, 10, 12):
                    terms[f"dist@{k}deg"] = distortion_loss(v, b["r"][:, :T], np.radians(k), losses.beta1)
                for k in (9, 15, 31):
                    terms[f"hf{k}"] = high_frequency_loss(v, b["fps"], k)
                terms["max_dev_real_deg"] = torch.rad2deg(theta.amax())
                j_out = jitter_deg_s(v, q_int, b["fps"])
                j_in = jitter_deg_s(b["r"][:, :T], q_int, b["fps"])
                a = acc.setdefault(name, {})
                for k, x in {**terms, "total": tot, "jitter": j_out, "atten": attenuation_db(j_in, j_out)}.items():
                    a.setdefault(k, []).append(float(x.mean()))
    keys = [
        "total",
        *LOSS_NAMES,
        "C0",
        "C1",
        "dist@8deg",
        "dist@10deg",
        "dist@12deg",
        "hf9",
        "hf15",
        "hf31",
        "max_dev_real_deg",
        "jitter",
        "atten",
    ]
    print("| path | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    for name, a in acc.items():
        print(f"| {name} | " + " | ".join(f"{np.mean(a[k]):.4g}" for k in keys) + " |")


def high_frequency_loss(v, fps, kernel: int = 15):
    """``mean |ω - boxcar_kernel(ω)|^2`` (rad^2/s^2): the high-pass of the virtual camera's body rate
    ``ω_t = log(v_t^-1 v_{t+1}) * fps`` (centred moving average, edges replicated). A candidate
    unsupervised stand-in for the residual-jitter metric, probed here, not a training loss."""
    from fwstab.geometry.quaternion import quat_log

    w = quat_log(quat_mul(quat_conj(v[..., :-1, :]), v[..., 1:, :])) * fps.reshape(-1, 1, 1)
    x = w.transpose(-1, -2)
    p = kernel // 2
    lp = torch.nn.functional.avg_pool1d(torch.nn.functional.pad(x, (p, p), mode="replicate"), kernel, stride=1)
    return (x - lp).pow(2).sum(-2).mean()


_cache: dict = {}


def _window(cw, s, wcfg):
    from fwstab.training.windows import ClipWindows

    key = (id(cw), wcfg.prior)
    if key not in _cache:
        _cache[key] = ClipWindows(cw.clip, cw.prep, wcfg)
    return _cache[key].window(s)


if __name__ == "__main__":
    main()

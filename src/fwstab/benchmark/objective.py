"""``fwstab benchmark objective``: the training losses of candidate paths against their ground truth.

Examples::

    fwstab benchmark objective data=data/synth-train split=val \
        'networks={paper: outputs/train/paper/checkpoints/last.ckpt}'
    fwstab benchmark objective data=data/synth-v5 'taus=[0.05,0.1,0.25,0.5,1.0]' losses.beta0_deg=10

Does the paper's unsupervised objective rank paths as the ground truth does? Any ``fwstab train`` override sets
the losses, the windows and the data (``conf/train.yaml``; the dataset is prepared as training prepares it). Over
every window of ``split``, each candidate path relative to the window's reference (as the network's output):
``none`` (the real camera), ``plain3d``, ``gyroflow_default``, ``lowpass`` (whole clip, then sliced), ``intended``
(the intended path moved into the gyro world, ``r ⊗ q_true^-1 ⊗ q_int``: what a perfect stabilizer renders) and
the output of each network of ``networks`` (name -> checkpoint; its own window inputs, prior and bank, on this
preparation). Per candidate, the mean over the windows of the five losses (:data:`fwstab.training.stages.
LOSS_NAMES`, each as training computes it), their weighted total (the run's ``losses.weights``) and the window's
ground-truth attenuation against the aligned intended path (dB).

``taus=[...]`` adds, per clip, ``plain3d`` at each time constant: the mean weighted total over the clip's windows
and the clip-level ground-truth attenuation, and the τ each prefers (the loss's lowest, the ground truth's
highest). JSON ``{"candidates": {name: {term: mean}}, "taus": {clip: {...}}}`` (``out=``, else
``benchmark_objective.json``).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.apps.train import build_module
from fwstab.benchmark.pathlevel import print_table, write_results
from fwstab.config import to_dataclass
from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_conj, quat_mul
from fwstab.metrics.evaluate import ground_truth_metrics
from fwstab.metrics.ground_truth import attenuation_db, jitter_deg_s
from fwstab.training.checkpoint import load_network
from fwstab.training.stages import LOSS_NAMES
from fwstab.training.windows import ClipWindows, WindowConfig, prior_path

#: candidate -> the classical prior it is (:func:`fwstab.training.windows.prior_path`)
CLASSICAL = {"plain3d": "plain3d", "gyroflow_default": "gyroflow", "lowpass": "lowpass"}
INTENDED = "intended"


def clip_paths(cw: ClipWindows) -> dict[str, np.ndarray]:
    """The whole-clip candidate paths ``(N, 4)`` of one clip in the gyro world (module docstring)."""
    t, q = cw.mid_t, cw.q_rows[:, cw.cfg.rows // 2]
    gt = cw.clip.gt()
    q_true = torch.as_tensor(gt.true_track().at(t, extrapolate=True))
    q_int = torch.as_tensor(gt.intended_track().at(t, extrapolate=True))
    out = {name: prior_path(p, t, q) for name, p in CLASSICAL.items()}
    out[INTENDED] = quat_mul(torch.as_tensor(q), quat_mul(quat_conj(q_true), q_int)).numpy()
    return out


def _networks(cfg: DictConfig) -> dict[str, tuple[Any, WindowConfig]]:
    nets = {}
    for name, path in (cfg.networks or {}).items():
        if not Path(str(path)).is_file():
            raise InputError(path, f"checkpoint for {name!r} not found")
        net, ncfg = load_network(str(path))
        nets[str(name)] = (net, to_dataclass(WindowConfig, ncfg["window"], f"{path}: window"))
    return nets


def benchmark_objective(cfg: DictConfig) -> dict[str, Any]:
    """The candidates' losses and ground truth over the windows, and the τ picks (module docstring)."""
    _, dm, module = build_module(cfg)
    ds = dm.dataset(str(cfg.split))
    if not len(ds):
        raise InputError(None, f"no windows in split {cfg.split!r}")
    nets = _networks(cfg)
    T = int(cfg.window.length)
    paths = {ci: clip_paths(cw) for ci, cw in enumerate(ds.clips)}
    own: dict[tuple[int, str], ClipWindows] = {}
    acc: dict[str, dict[str, list[float]]] = {}
    with torch.no_grad():
        for i in range(len(ds)):
            ci, s = ds.index[i]
            cw = ds.clips[ci]
            b = {k: v[None] for k, v in ds[i].items()}
            ref_inv = quat_conj(torch.as_tensor(cw.q_rows[s, cw.cfg.rows // 2]))

            def rel(a: np.ndarray, s=s, ref_inv=ref_inv) -> torch.Tensor:
                return quat_mul(ref_inv, torch.as_tensor(a[s : s + T])).float()[None]

            cands = {"none": b["r"][:, :T], **{k: rel(v) for k, v in paths[ci].items()}}
            for name, (net, wcfg) in nets.items():
                key = (ci, name)
                if key not in own:
                    own[key] = ClipWindows(cw.clip, cw.prep, replace(wcfg, length=T))
                module.net = net
                cands[name] = module({k: v[None] for k, v in own[key].window(s).items()})
            q_int = cands[INTENDED]
            j_in = jitter_deg_s(b["r"][:, :T].double(), q_int.double(), b["fps"])
            for name, v in cands.items():
                terms = module.compute_losses(b, v, LOSS_NAMES)
                got = {k: float(x) for k, x in terms.items()}
                got["total"] = float(module.weighted_total(terms))
                got["attenuation_db"] = float(attenuation_db(j_in, jitter_deg_s(v.double(), q_int.double(), b["fps"])))
                a = acc.setdefault(name, {})
                for k, x in got.items():
                    a.setdefault(k, []).append(x)
    cand = {name: {k: float(np.mean(x)) for k, x in a.items()} for name, a in acc.items()}
    result: dict[str, Any] = {"split": str(cfg.split), "windows": len(ds), "candidates": cand}
    keys = ["total", *LOSS_NAMES, "attenuation_db"]
    body = [[name, *(c.get(k) for k in keys)] for name, c in cand.items()]
    print_table(f"training losses of candidate paths over {len(ds)} {cfg.split} windows", ["path", *keys], body, 5)
    if cfg.taus:
        result["taus"] = tau_picks(module, ds, [float(x) for x in cfg.taus], T)
    write_results(cfg, "benchmark_objective", result)
    return result


def tau_picks(module, ds, taus: list[float], T: int) -> dict[str, Any]:
    """Per clip: ``plain3d`` at each τ, its mean weighted training loss over the clip's windows and its clip-level
    ground-truth attenuation, and the τ each prefers."""
    out: dict[str, Any] = {}
    with torch.no_grad():
        for cw in ds.clips:
            t, q = cw.mid_t, cw.q_rows[:, cw.cfg.rows // 2]
            loss, gt = [], []
            for tau in taus:
                p = prior_path("plain3d", t, q, tau)
                gt.append(ground_truth_metrics(cw.clip, {"t": t, "q_virtual": p, "q_real": q})["attenuation_db"])
                tot = []
                for s in cw.starts:
                    b = {k: v[None] for k, v in cw.window(s).items()}
                    ref_inv = quat_conj(torch.as_tensor(q[s]))
                    v = quat_mul(ref_inv, torch.as_tensor(p[s : s + T])).float()[None]
                    tot.append(float(module.weighted_total(module.compute_losses(b, v, LOSS_NAMES))))
                loss.append(float(np.mean(tot)))
            out[cw.clip.id] = {
                "loss": loss,
                "attenuation_db": [float(x) for x in gt],
                "loss_picks": taus[int(np.argmin(loss))],
                "truth_picks": taus[int(np.argmax(gt))],
            }
    header = ["clip", *(f"tau {x:g}: loss / dB" for x in taus), "loss picks", "truth picks"]
    body = [
        [cid, *(f"{a:.5f} / {b:.1f}" for a, b in zip(r["loss"], r["attenuation_db"], strict=True)),
         r["loss_picks"], r["truth_picks"]]
        for cid, r in out.items()
    ]  # fmt: skip
    print_table("plain3d time constants: the training loss's pick against the ground truth's", header, body)
    return out


main = hydra_app("benchmark_objective", torch_threads=1)(benchmark_objective)

if __name__ == "__main__":
    main()

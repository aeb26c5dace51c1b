"""``fwstab benchmark training [fwstab.train overrides]``: training speed as a tracked figure.

On the training dataset (the embedded default unless ``data=`` is given), with the model and losses the
overrides describe, it runs ``bench.steps`` training steps of the chosen stage (default: the last one, every
loss on) and prints

- the iterations/s of the plain step (next batch, forward, weighted loss, backward, Adam step), timed as a
  whole;
- a breakdown of one step into data loading, the network's forward, each loss term's forward and backward
  (measured term by term, the graph kept: each term's backward includes the network's backward it
  triggers, so the parts add up to more than the plain step), and the optimizer step: ms per step and share
  of the parts' sum;
- each term's share of the weighted loss value, so a term that costs much and weighs little stands out.

Figures depend on the machine and its load: compare runs made on the same machine at the same time.
"""

from __future__ import annotations

import time
from typing import Any

import torch
from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.apps.train import build_module, schedule_from


def _batches(dm):
    while True:
        yield from dm.train_dataloader()


def benchmark_training(cfg: DictConfig) -> dict[str, Any]:
    torch.manual_seed(int(cfg.seed))
    _, dm, module = build_module(cfg)
    stage = schedule_from(cfg).stages[int(cfg.bench.stage)]
    w = module.loss_cfg.weights
    names = module.training_terms(stage.losses)
    opt = torch.optim.Adam(module.net.parameters(), lr=stage.lr)
    it = _batches(dm)
    n_steps, warm = int(cfg.bench.steps), int(cfg.bench.warmup)

    def step(batch) -> None:
        opt.zero_grad(set_to_none=True)
        v = module(batch)
        terms = module.compute_losses(batch, v, names)
        module.weighted_total(terms).backward()
        opt.step()

    for _ in range(warm):
        step(next(it))
    t0 = time.perf_counter()
    for _ in range(n_steps):
        step(next(it))
    its = n_steps / (time.perf_counter() - t0)

    parts: dict[str, float] = {}
    values: dict[str, float] = {}
    for _ in range(n_steps):
        a = time.perf_counter()
        batch = next(it)
        b = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        v = module(batch)
        c = time.perf_counter()
        parts["data"] = parts.get("data", 0.0) + b - a
        parts["network forward"] = parts.get("network forward", 0.0) + c - b
        for n in names:
            s = time.perf_counter()
            t = module.compute_losses(batch, v, (n,))[n] * w.get(n, 1.0)
            t.backward(retain_graph=True)
            parts[f"loss {n} (fwd + bwd)"] = parts.get(f"loss {n} (fwd + bwd)", 0.0) + time.perf_counter() - s
            values[n] = values.get(n, 0.0) + float(t.detach())
        s = time.perf_counter()
        opt.step()
        parts["optimizer"] = parts.get("optimizer", 0.0) + time.perf_counter() - s
    total = sum(parts.values())
    vt = sum(values.values()) or 1.0
    print(
        f"training step ({stage.name!r} stage, losses {', '.join(names)}; batch {cfg.loader.batch_size} x "
        f"{cfg.window.length} frames; torch threads {torch.get_num_threads()}): {its:.2f} it/s "
        f"({1000 / its:.0f} ms/step)"
    )
    print(f"  {'part':<40} {'ms/step':>8} {'time %':>7} {'loss value %':>13}")
    for k, sec in parts.items():
        n = k[5:].split(" (")[0] if k.startswith("loss ") else None
        share = f"{100 * values[n] / vt:12.1f}%" if n else f"{'':>13}"
        print(f"  {k:<40} {1000 * sec / n_steps:8.1f} {100 * sec / total:6.1f}% {share}")
    return {
        "it_per_s": its,
        "ms_per_step": {k: 1000 * s / n_steps for k, s in parts.items()},
        "value_share": {k: x / vt for k, x in values.items()},
    }


main = hydra_app("benchmark_training")(benchmark_training)

if __name__ == "__main__":
    main()

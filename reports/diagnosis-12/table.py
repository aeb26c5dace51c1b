"""Collects the rows: outputs/train/<row>/{metrics.yaml, clip_val.json, clip_val5.json, wall_s.txt} ->
a markdown table (window-level val metrics as logged by training, clip-level val scores of the inference
path, clip-level scores on the 5-clip val set)."""

import json
import sys
from pathlib import Path

import yaml

rows = sys.argv[1:]
print(
    "| row | window val jitter deg/s | window val atten dB | clip val jitter | clip val atten dB | clip val dev deg "
    "| val5 jitter | val5 atten dB | val5 dev deg | training (steps / s, shared CPU) |"
)
print("|---|---|---|---|---|---|---|---|---|---|")
for r in rows:
    d = Path("outputs/train") / r
    m = yaml.safe_load((d / "metrics.yaml").read_text())["val"] if (d / "metrics.yaml").exists() else {}

    def cj(name):
        f = d / name  # noqa: B023
        if not f.exists():
            return None
        return next(iter(json.loads(f.read_text()).values()))["mean"]

    c, c5 = cj("clip_val.json"), cj("clip_val5.json")
    w = ""
    if (d / "tb").exists():
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        ea = EventAccumulator(str(d / "tb"))
        ea.Reload()
        sc = ea.Scalars("train/loss")
        dt = sc[-1].wall_time - sc[0].wall_time
        w = f"{sc[-1].step - sc[0].step} it / {dt:.0f} s = {(sc[-1].step - sc[0].step) / dt:.2f} it/s"
    f = lambda x, k: "" if x is None or k not in x else f"{x[k]:.2f}"  # noqa: E731
    print(
        f"| {r} | {m.get('val/jitter_deg_s', float('nan')):.2f} | {m.get('val/attenuation_db', float('nan')):.2f} "
        f"| {f(c, 'jitter_deg_s')} | {f(c, 'attenuation_db')} | {f(c, 'deviation_deg')} "
        f"| {f(c5, 'jitter_deg_s')} | {f(c5, 'attenuation_db')} | {f(c5, 'deviation_deg')} | {w} |"
    )

"""Per-clip val5 attenuation (dB) of the reference smoothers and every row's clip_val5.json."""

import json
import sys
from pathlib import Path

ref = json.loads(Path("reports/diagnosis-12/ref_val5.json").read_text())
rows = {k: v for k, v in ref.items() if k != "r00_full"}
for r in sys.argv[1:]:
    f = Path("outputs/train") / r / "clip_val5.json"
    if f.exists():
        rows.update(json.loads(f.read_text()))
clips = [c["clip"] for c in next(iter(rows.values()))["clips"]]
print("| path | " + " | ".join(c.split("-", 2)[2] for c in clips) + " | mean |")
print("|---|" + "---|" * (len(clips) + 1))
for n, v in rows.items():
    print(
        f"| {n} | "
        + " | ".join(f"{c['attenuation_db']:.1f}" for c in v["clips"])
        + f" | {v['mean']['attenuation_db']:.2f} |"
    )

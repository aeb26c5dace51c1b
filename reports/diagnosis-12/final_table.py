"""reports/diagnosis-12/final_<name>.json -> a markdown table of the paper's metrics on the val clips."""

import json
import sys
from pathlib import Path

keys = ["stability", "stability_mean", "distortion", "cropping", "jitter_deg_s", "attenuation_db", "wobble_deg"]
print("| path | " + " | ".join(keys) + " |")
print("|---|" + "---|" * len(keys))
for n in sys.argv[1:]:
    m = json.loads(Path(f"reports/diagnosis-12/final_{n}.json").read_text())["mean"]
    print(f"| {n} | " + " | ".join(f"{m[k]:.3f}" for k in keys) + " |")

"""The paper's metrics (stabilize + SIFT stability / distortion / cropping, plus ground truth from the warp) on
the val clips of data/synth-train, for a checkpoint (``fwstab.final_eval.evaluate_clips``, what
``final_eval=true`` runs after training) or a classical method (``fwstab.stabilize method=<m>`` + the same
scoring).

    PYTHONPATH=src python reports/diagnosis-12/final_eval.py NAME (ckpt path | method name) OUT_JSON
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from fwstab.data.dataset import Dataset
from fwstab.final_eval import KEYS, evaluate_clips

name, what, out_json = sys.argv[1:4]
root = Path("data/synth-train")
clips = [root / "clips" / c for c in Dataset.load(root).ids("val")]
out_dir = Path("outputs/final_eval") / name
if what.endswith(".ckpt"):
    res = evaluate_clips(Path(what), clips, out_dir)
else:
    from fwstab.metrics.evaluate import evaluate_videos
    from fwstab.stabilize.app import stabilize
    from fwstab.utils.app import compose_config

    out_dir.mkdir(parents=True, exist_ok=True)
    per = {}
    for d in clips:
        out = out_dir / f"{d.name}.mp4"
        cfg = compose_config(
            "stabilize", [f"input={d}", f"out={out}", "overwrite=true", "path_plot=false", f"method={what}"]
        )
        stabilize(cfg)
        r = evaluate_videos(d, out)
        per[d.name] = {k: r.get(a, {}).get(b) for k, (a, b) in KEYS.items()}
    res = {"mean": {k: float(np.mean([v[k] for v in per.values()])) for k in KEYS}, "clips": per}
Path(out_json).write_text(json.dumps(res, indent=1))
print(name, json.dumps(res["mean"]))

"""After training (``fwstab.train``'s ``final_eval``): stabilize each validation clip at its own resolution
with the trained checkpoint (the ``model`` method, the shared warp and adaptive zoom) and score it with the
paper's metrics (stability, distortion, cropping from SIFT homographies) and, on synthetic clips, the
ground-truth metrics. The means go
to TensorBoard (``final/...``) and ``metrics.yaml``; the stabilized videos stay in ``<run>/final_eval/``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fwstab.errors import FwstabError

KEYS = {
    "stability": ("stability", "min"),
    "stability_mean": ("stability", "mean"),
    "distortion": ("distortion", "min"),
    "cropping": ("cropping", "mean"),
    "jitter_deg_s": ("ground_truth", "jitter_deg_s"),
    "attenuation_db": ("ground_truth", "attenuation_db"),
    "wobble_deg": ("ground_truth", "wobble_deg"),
}


def evaluate_clips(checkpoint: Path, clip_dirs: list[Path], out_dir: Path) -> dict[str, Any]:
    """Per-clip scores and their means; a clip that fails is reported with its error."""
    from fwstab.methods.model import ModelMethod
    from fwstab.metrics.evaluate import evaluate_videos
    from fwstab.stabilize.api import stabilize_source
    from fwstab.stabilize.app import options_for

    method = ModelMethod(str(checkpoint))
    options = options_for(["overwrite=true", "path_plot=false"])
    per_clip: dict[str, Any] = {}
    out_dir.mkdir(parents=True, exist_ok=True)
    for d in clip_dirs:
        out = out_dir / f"{d.name}.mp4"
        try:
            stabilize_source(d, method, out, options)
            res = evaluate_videos(d, out)
            per_clip[d.name] = {k: res.get(a, {}).get(b) for k, (a, b) in KEYS.items()}
        except FwstabError as err:
            per_clip[d.name] = {"error": str(err)}
    means = {}
    for k in KEYS:
        vals = [v[k] for v in per_clip.values() if isinstance(v.get(k), (int, float))]
        if vals:
            means[k] = float(np.mean(vals))
    return {"mean": means, "clips": per_clip}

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
    from fwstab.apps.stabilize import options_for
    from fwstab.methods.model import Model
    from fwstab.metrics.evaluate import evaluate_videos
    from fwstab.stabilize.api import stabilize_source

    method = Model(str(checkpoint))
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


def path_scores(checkpoint: Path, root: Path, clip_ids: list[str]) -> dict[str, Any]:
    """Ground truth on whole clips, without rendering: the trained model's virtual path (the inference of
    ``method=model``: overlapping windows, blending), the same network zeroed (the untrained start: its
    prior, or the real camera without one), and beside them ``gyroflow_default`` and ``plain3d`` on the same
    real path (the gyro-integrated middle row, cached sync applied), scored by
    :func:`fwstab.metrics.evaluate.ground_truth_metrics` (jitter deg/s, attenuation dB, deviation deg)."""
    from fwstab.data.dataset import Dataset
    from fwstab.geometry.rotations import qmul
    from fwstab.methods.model import Model
    from fwstab.metrics.evaluate import ground_truth_metrics
    from fwstab.training.windows import prior_path

    method = Model(str(checkpoint))
    ds = Dataset.load(root)
    rows: dict[str, list[dict[str, Any]]] = {}
    for cid in clip_ids:
        clip = ds.clip(cid)
        if not clip.has_gt:
            continue
        cw = method.clip_windows(clip)
        mid = cw.cfg.rows // 2
        q_real = cw.q_rows[:, mid]
        t = cw.mid_t
        paths = {
            "input (no stabilization)": q_real,
            "gyroflow_default": prior_path("gyroflow", t, q_real),
            "plain3d": prior_path("plain3d", t, q_real),
            "lowpass": prior_path("lowpass", t, q_real),
            "model (untrained: network zeroed)": q_real if method.net.prior == "none" else cw.q_prior,
        }
        delta, corr = method.outputs(clip, windows=cw)
        paths["model"] = qmul(q_real, delta)
        for name, qv in paths.items():
            real = qmul(q_real, corr) if name == "model" else q_real  # a correcting network's real camera
            g = ground_truth_metrics(clip, {"t": t, "q_virtual": qv, "q_real": real})
            rows.setdefault(name, []).append(
                {"clip": cid, **{k: float(g[k]) for k in ("jitter_deg_s", "attenuation_db", "deviation_deg")}}
            )
    out: dict[str, Any] = {}
    for name, rs in rows.items():
        mean = {k: float(np.mean([r[k] for r in rs])) for k in ("jitter_deg_s", "attenuation_db", "deviation_deg")}
        out[name] = {"mean": mean, "clips": rs}
    return out


def format_path_scores(split: str, scores: dict[str, Any]) -> str:
    lines = [f"ground truth on whole {split} clips (mean of {len(next(iter(scores.values()))['clips'])}):"]
    lines.append(f"  {'path':<36} {'jitter deg/s':>12} {'atten. dB':>9} {'dev. deg':>8}")
    for name, s in scores.items():
        m = s["mean"]
        lines.append(f"  {name:<36} {m['jitter_deg_s']:12.2f} {m['attenuation_db']:9.2f} {m['deviation_deg']:8.2f}")
    return "\n".join(lines)

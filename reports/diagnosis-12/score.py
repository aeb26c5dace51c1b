"""Clip-level ground-truth scores of virtual paths on a dataset split (issue #12 diagnosis).

    PYTHONPATH=src python reports/diagnosis-12/score.py [--split val] [--data data/synth-train] \
        [--method none|plain3d|gyroflow_default ...] [--ckpt NAME=path/to/last.ckpt ...]

For every clip of the split: the real path is the gyro-integrated middle-row orientation the training windows
use (cached sync offset applied); a classical method smooths it on the whole clip; a checkpoint runs the
inference path of ``method=model`` (``ModelMethod.corrections``: overlapping windows, triangular blending).
The scores are ``fwstab.metrics.evaluate.ground_truth_metrics`` on the path (effective virtual camera in the
ground-truth world, no warp): jitter (deg/s), attenuation (dB), deviation from the intended path (deg); the
table prints their means over the clips. No video is rendered (the paper's image metrics need final_eval).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def lowpass_path(t, q, fc: float, order: int = 2):
    """A zero-phase Butterworth low-pass (``order``, cutoff ``fc`` Hz, ``filtfilt``) of the path's rotation
    vectors relative to the clip's middle frame (a diagnostic smoother with a sharper band split than the
    exponential ones; not a shipped method)."""
    from scipy.signal import butter, filtfilt

    from fwstab.smoothing.base import qconj, qexp, qlog, qmul

    ref = q[len(q) // 2]
    rv = qlog(qmul(qconj(ref)[None], q))
    fs = 1.0 / float(np.median(np.diff(t)))
    b, a_ = butter(order, fc / (fs / 2))
    return qmul(ref[None], qexp(filtfilt(b, a_, rv, axis=0, padtype="odd", padlen=min(len(rv) - 1, 3 * 60))))


def real_path(clip, cache):
    """``(t, q_real)``: the gyro-integrated middle-row orientation the training windows use (cached sync offset
    applied) at the frames' middle-row times."""
    from fwstab.motion.prepare import PreparedClip
    from fwstab.training.windows import ClipWindows, WindowConfig

    cw = ClipWindows(clip, PreparedClip(cache / clip.id), WindowConfig())
    mid = cw.cfg.rows // 2
    ft = clip.frame_times().t_start
    t = ft + (np.linspace(0, clip.camera.height - 1, cw.cfg.rows)[mid]) / clip.camera.height * clip.meta.readout
    return t, cw.q_rows[:, mid]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="data/synth-train")
    ap.add_argument("--split", default="val")
    ap.add_argument("--method", action="append", default=[])
    ap.add_argument("--ckpt", action="append", default=[], help="NAME=path")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()

    from fwstab.data.dataset import Dataset
    from fwstab.training.windows import prior_path
    from fwstab.metrics.evaluate import ground_truth_metrics
    from fwstab.smoothing.base import qmul

    root = Path(a.data)
    ds = Dataset.load(root)
    caches = sorted((root / "cache").glob("prepare-*"))
    ids = ds.ids(a.split)
    models = {}
    for spec in a.ckpt:
        name, path = spec.split("=", 1)
        from fwstab.methods.model import ModelMethod

        models[name] = ModelMethod(path)
    rows: dict[str, list[dict]] = {}
    for cid in ids:
        clip = ds.clip(cid)
        if models:  # the first checkpoint's preparation (made now when missing) gives the real path's sync
            cache = next(iter(models.values()))._prepared(clip).dir.parent
        else:
            cache = caches[0]
        t, q_real = real_path(clip, cache)
        paths = {}
        for m in a.method:
            if m.startswith("lowpass:"):
                paths[m] = lowpass_path(t, q_real, float(m.split(":")[1]))
                continue
            if m.startswith("causal:"):  # causal:<tau>:<lookahead frames>
                _, tau, la = m.split(":")
                paths[m] = prior_path("causal", t, q_real, float(tau), int(la))
                continue
            if m.startswith("plain3d:"):
                paths[m] = prior_path("plain3d", t, q_real, float(m.split(":")[1]))
                continue
            key = {"none": "none", "plain3d": "plain3d", "gyroflow_default": "gyroflow", "lowpass": "lowpass"}[m]
            paths[m] = prior_path(key, t, q_real)
        for name, mm in models.items():
            paths[name] = qmul(q_real, mm.corrections(clip))
        for name, qv in paths.items():
            g = ground_truth_metrics(clip, {"t": t, "q_virtual": qv, "q_real": q_real})
            rows.setdefault(name, []).append(
                {
                    "clip": cid,
                    **{k: g[k] for k in ("jitter_deg_s", "input_jitter_deg_s", "attenuation_db", "deviation_deg")},
                }
            )
    out = {}
    print(f"{'path':<28} {'jitter deg/s':>12} {'atten dB':>9} {'dev deg':>8}   per clip (dB)")
    for name, rs in rows.items():
        m = {k: float(np.mean([r[k] for r in rs])) for k in ("jitter_deg_s", "attenuation_db", "deviation_deg")}
        out[name] = {"mean": m, "clips": rs}
        per = " ".join(f"{r['clip']}:{r['attenuation_db']:.1f}" for r in rs)
        print(f"{name:<28} {m['jitter_deg_s']:12.2f} {m['attenuation_db']:9.2f} {m['deviation_deg']:8.2f}   {per}")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()

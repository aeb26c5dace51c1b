"""The zoom guard (issue #12, the footage crop), path level on validation clips: per clip, the model's path as
``method=model`` plans it (``zoom_guard`` off), the same guarded (:func:`fwstab.stabilize.zoom_limit.guard_zoom`),
its prior alone (the residual zeroed) and ``gyroflow_default``, each with the default adaptive zoom at the
clip's size: ground-truth attenuation (dB) and the mean / max zoom (mean 1 / zoom ~ the crop the adaptive zoom
leaves). No video is rendered.

    PYTHONPATH=src python reports/diagnosis-12/s10/guard_v20.py --data data/synth-v20 --ckpt <ckpt> --json out.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from fwstab.data.dataset import Dataset
from fwstab.data.source import load_source
from fwstab.methods.contract import PlanContext
from fwstab.methods.gyroflow_default import GyroflowDefaultMethod
from fwstab.methods.model import ModelMethod
from fwstab.metrics.evaluate import ground_truth_metrics
from fwstab.stabilize.zoom_limit import guard_zoom
from fwstab.warp.zoom import AdaptiveZoom


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="data/synth-v20")
    ap.add_argument("--split", default="val")
    ap.add_argument("--ckpt", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    ds = Dataset.load(Path(a.data))
    model, gyro = ModelMethod(a.ckpt), GyroflowDefaultMethod()
    rows_out = {}
    for cid in ds.ids(a.split):
        clip = ds.clip(cid)
        src = load_source(clip.dir, time_offset=float(model._prepared(clip).sync()["offset"]))  # the model's sync
        cam = src.camera
        size, fps = (cam.width, cam.height), float(src.fps)
        ctx = PlanContext(src, (0, src.n_frames), np.linspace(0.0, cam.height - 1.0, 17))
        plan = model.plan(ctx)
        t0 = time.perf_counter()
        guarded, n = guard_zoom(plan, AdaptiveZoom(), cam, size, fps)
        guard_s = time.perf_counter() - t0
        plans = {
            "model": plan,
            "model+guard": guarded,
            "prior": plan.with_virtual(plan.q_fallback),
            "gyroflow_default": gyro.plan(ctx),
        }
        out = {"guarded_frames": n, "guard_s": guard_s}
        for name, p in plans.items():
            z = AdaptiveZoom()(cam, p.q_virtual, p.q_rows, size[0], size[1], fps)
            g = ground_truth_metrics(clip, {"t": p.t, "q_virtual": p.plot_virtual, "q_real": p.plot_real})
            out[name] = {
                "atten_db": float(g["attenuation_db"]),
                "zoom_mean": float(np.mean(z)),
                "zoom_max": float(np.max(z)),
                "crop": float(np.mean(1.0 / z)),
            }
        rows_out[cid] = out
        print(
            cid,
            n,
            f"{guard_s:.2f}s",
            " ".join(f"{k}:{v['atten_db']:.2f}/{v['crop']:.3f}" for k, v in out.items() if isinstance(v, dict)),
            flush=True,
        )
    names = ["model", "model+guard", "prior", "gyroflow_default"]
    print(f"{'path':<18} {'atten dB':>9} {'crop':>6} {'zoom max':>8}")
    for k in names:
        print(
            f"{k:<18} {np.mean([r[k]['atten_db'] for r in rows_out.values()]):9.2f} "
            f"{np.mean([r[k]['crop'] for r in rows_out.values()]):6.3f} "
            f"{np.mean([r[k]['zoom_max'] for r in rows_out.values()]):8.3f}"
        )
    if a.json:
        Path(a.json).write_text(json.dumps(rows_out, indent=1))


if __name__ == "__main__":
    main()

"""The best ground-truth attenuation any path inside a crop budget can reach (issue 16's bars, path level).

The SPEC's residual jitter is the RMS of the per-frame change of ``e_t = log(q_int_t^-1 ⊗ q_eff_t)`` (the
effective virtual camera against the intended path). With the target ``f_t = q_real_t ⊗ q_true_t^-1 ⊗ q_int_t``
(the intended path moved into the gyro path's world, frame by frame, so that the effective camera of ``v = f`` is
exactly the intended one) ``e_t = log(f_t^-1 ⊗ v_t)``, and ``optimal_path`` with ``relative=True``, velocity
weight 1 and no other term minimises exactly ``sum_t |e_{t+1} - e_t|^2``, the metric's square, subject to the
same crop constraints ``method=optimal`` uses (every border point of the output at ``max_zoom`` inside the source,
every row, the lens), linearised and re-linearised (``--iterations``), one window per clip. Frames no path can hold
take the slack (as ``optimal``); they are counted. This oracle needs the ground truth (the intended and the true
camera): no method can do better inside the budget, up to the linearisation (checked: the adaptive zoom's need of
the result is printed beside it).

Beside it, on the same clips and offsets: ``gyroflow_default`` (unlimited zoom) and ``optimal`` (the shipped
defaults), both through the same path-level evaluation as ``quick_eval.py``.

python reports/optimal-16/oracle_bound.py [--max-zoom 1.1] [--iterations 8] <clip dir>...
"""

from __future__ import annotations

import argparse

import numpy as np
import yaml

from fwstab.data.source import load_source
from fwstab.methods.contract import PlanContext
from fwstab.methods.gyroflow_default import GyroflowDefaultMethod
from fwstab.methods.optimal import MARGIN_PER_640, OptimalMethod, crop_constraints
from fwstab.metrics.evaluate import ground_truth_metrics
from fwstab.smoothing.base import qconj, qmul
from fwstab.smoothing.optimal_path import OptimalPathOptions, optimal_path
from fwstab.warp.zoom import AdaptiveZoom


def zoom_need(plan_q: np.ndarray, q_rows: np.ndarray, src) -> tuple[float, float]:
    """(max need, mean crop) of the default adaptive zoom for the virtual path."""
    zp = AdaptiveZoom()
    z = zp(src.camera, plan_q, q_rows, src.camera.width, src.camera.height, float(src.fps))
    return float(zp.last_required.max()), float(np.mean(1.0 / z))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("clips", nargs="+")
    ap.add_argument("--max-zoom", type=float, default=1.1)
    ap.add_argument("--iterations", type=int, default=8)
    a = ap.parse_args()
    rows_all = []
    print(f"max_zoom {a.max_zoom}: attenuation dB (zoom need max / mean crop); oracle = best path inside the budget")
    for c in a.clips:
        off = yaml.safe_load(open(f"{c}/gt/info.yaml"))["time_offset_s"]
        src = load_source(c, time_offset=off)
        rows = np.linspace(0.0, src.camera.height - 1.0, 17)
        ctx = PlanContext(src, (0, src.n_frames), rows)
        real = ctx.real_path()
        gt = src.clip.gt()
        q_true = gt.true_track().at(real.t, extrapolate=True)
        q_int = gt.intended_track().at(real.t, extrapolate=True)
        target = qmul(qmul(real.q_mid, qconj(q_true)), q_int)
        margin = MARGIN_PER_640 * src.camera.width / 640.0
        fn = crop_constraints(src.camera, real.q_rows, a.max_zoom, 12, margin)
        n = len(real.t)
        o = OptimalPathOptions(
            velocity=1.0, acceleration=0.0, jerk=0.0, follow=0.0, relative=True, window=n, overlap=0,
            iterations=a.iterations,
        )
        res = optimal_path(real.q_mid, fn, o, target)
        held = int((res.violation * src.camera.fx > 0.5).sum())
        out = {}
        plan = {"t": real.t, "q_virtual": res.q_virtual, "q_real": real.q_mid}
        out["oracle"] = ground_truth_metrics(src.clip, plan)
        out["oracle"]["need"] = zoom_need(res.q_virtual, real.q_rows, src)
        for name, m in (("gyroflow", GyroflowDefaultMethod()), ("optimal", OptimalMethod(max_zoom=a.max_zoom))):
            p = m.plan(ctx)
            out[name] = ground_truth_metrics(src.clip, {"t": p.t, "q_virtual": p.q_virtual, "q_real": p.plot_real})
            out[name]["need"] = zoom_need(p.q_virtual, real.q_rows, src)
        row = [out[k]["attenuation_db"] for k in ("gyroflow", "optimal", "oracle")]
        rows_all.append(row)
        cells = "  ".join(
            f"{k} {out[k]['attenuation_db']:6.2f} ({out[k]['need'][0]:.3f}/{out[k]['need'][1]:.3f})"
            for k in ("gyroflow", "optimal", "oracle")
        )
        print(f"{c.rstrip('/').split('/')[-1]:26s} {cells}  oracle frames over {held}", flush=True)
    m = np.mean(rows_all, axis=0)
    print(f"{'MEAN':26s} gyroflow {m[0]:6.2f}  optimal {m[1]:6.2f}  oracle {m[2]:6.2f}  "
          f"(oracle - gyroflow {m[2] - m[0]:+.2f} dB; the bar: >= -2)")


if __name__ == "__main__":
    main()

"""Path-level evaluation without rendering: ground-truth attenuation / deviation (fwstab.metrics.evaluate's
ground_truth_metrics on the plan) and the shared adaptive zoom's need (AdaptiveZoom, default max 3.0) for a
method on clips, using the ground-truth IMU time offset (gt/info.yaml) instead of the sync.

python reports/optimal-16/quick_eval.py [--post] <clip dir>... -- method=optimal [method.x=...] [horizon_lock=..]
  [warp.zoom.max_zoom=1.1 warp.zoom.limit_iterations=5]
(--post: the horizon lock as the post-step even for a method that levels itself). The zoom is the run's
warp.zoom (default: adaptive, max 3.0) with the zoom limit's re-plans (fwstab.stabilize.zoom_limit) as in
stabilize; "over" = frames still over max_zoom.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import torch
import yaml

from fwstab.data.source import load_source
from fwstab.methods.contract import PlanContext
from dataclasses import replace

from fwstab.methods.horizon import lock_horizon, plan_levelled
from fwstab.metrics.evaluate import ground_truth_metrics
from fwstab.metrics.ground_truth import effective_virtual, horizon_roll_deg
from fwstab.stabilize.app import method_and_options
from fwstab.stabilize.zoom_limit import fit_zoom_limit, toward_real
from fwstab.warp.zoom import AdaptiveZoom


def horizon_rms_deg(clip, plan) -> float:
    """RMS roll (deg) of the output camera (the effective virtual camera in the ground-truth world) against
    the level horizon (the synthetic world's gravity, +y)."""
    gt = clip.gt()
    q_true = torch.as_tensor(gt.true_track().at(plan.t, extrapolate=True))
    q_eff = effective_virtual(q_true, torch.as_tensor(plan.plot_real), torch.as_tensor(plan.q_virtual))
    return float(horizon_roll_deg(q_eff).pow(2).mean().sqrt())


def main(argv: list[str]) -> None:
    post = "--post" in argv
    argv = [a for a in argv if a != "--post"]
    k = argv.index("--")
    clips, overrides = argv[:k], argv[k + 1 :]
    method, opts = method_and_options(overrides)
    rows_all = []
    for c in clips:
        off = yaml.safe_load(open(f"{c}/gt/info.yaml"))["time_offset_s"]
        src = load_source(c, time_offset=off)
        rows = np.linspace(0.0, src.camera.height - 1.0, 17)
        t0 = time.perf_counter()
        ctx = PlanContext(src, (0, src.n_frames), rows)
        if post:
            plan = lock_horizon(method.plan(ctx), ctx, float(opts.horizon_lock), float(opts.pitch_lock))
        else:
            plan = plan_levelled(method, ctx, float(opts.horizon_lock), float(opts.pitch_lock))
        zp = opts.warp.zoom or AdaptiveZoom()
        lock = (float(opts.horizon_lock), float(opts.pitch_lock))
        replan = None  # as fwstab.stabilize.api._zoom_fit (session 12: the toward_real re-plans too)
        if method.limits_smoothing:
            replan = lambda c: plan_levelled(method, replace(ctx, smoothing_limit=c), *lock)  # noqa: E731
        elif method.uses_imu:
            replan = lambda c, p=plan: toward_real(p, rows, src.camera.height, c)  # noqa: E731
        size = (src.camera.width, src.camera.height)
        fit = fit_zoom_limit(plan, replan, zp, src.camera, size, float(src.fps))
        plan, z = fit.plan, fit.zoom
        sec = time.perf_counter() - t0
        gt = ground_truth_metrics(src.clip, {"t": plan.t, "q_virtual": plan.q_virtual, "q_real": plan.plot_real})
        req = zp.last_required
        over = int(zp.last_infeasible)
        hz = f" horizon {horizon_rms_deg(src.clip, plan):.2f} deg"
        ms = sec / src.n_frames * 1e3
        row = (gt["attenuation_db"], gt["deviation_deg"], float(np.mean(1 / z)), float(req.max()), ms)
        rows_all.append(row)
        print(
            f"{c.split('/')[-1]:28s} atten {row[0]:6.2f} dB dev {row[1]:5.2f} crop {row[2]:.3f} req_max {row[3]:.3f} "
            f"{row[4]:.1f} ms/frame{hz} over {over} replans {fit.replans} lowered {fit.lowered}",
            flush=True,
        )
    m = np.mean(rows_all, axis=0)
    print(f"{'MEAN':28s} atten {m[0]:6.2f} dB dev {m[1]:5.2f} crop {m[2]:.3f} req_max {m[3]:.3f} {m[4]:.1f} ms/frame")


if __name__ == "__main__":
    main(sys.argv[1:])

"""``fwstab benchmark oracle``: the best ground-truth attenuation any path inside a crop budget reaches.

Examples::

    fwstab benchmark oracle data=data/synth-v20 max_zoom=1.1
    fwstab benchmark oracle data=data/synth-bench split=test max_zoom=1.1 iterations=8

The SPEC's residual jitter is the RMS of the per-frame change of ``e_t = log(q_int_t^-1 ⊗ q_eff_t)`` (the effective
virtual camera against the intended path). With the target ``f_t = q_real_t ⊗ q_true_t^-1 ⊗ q_int_t`` (the
intended path moved into the gyro path's world frame by frame, so that the effective camera of ``v = f`` is exactly
the intended one), ``e_t = log(f_t^-1 ⊗ v_t)``, and :func:`fwstab.smoothing.optimal_path.optimal_path` with
``relative=True``, velocity weight 1 and no other term minimises exactly ``sum_t |e_{t+1} - e_t|^2``, the metric's
square, under the crop constraints ``method=optimal`` uses (:func:`fwstab.methods.optimal.crop_constraints`: every
border point of the output at ``max_zoom`` inside the source, for every row, through the lens), re-linearised
``iterations`` times, one window per clip. Frames no path holds take the slack (as ``optimal``); they are counted
(``unheld``). So no method can do better inside the budget, up to the linearisation (the shared adaptive zoom's
need of the result is printed beside it as the check).

Beside it, on the same clips and offsets (:mod:`fwstab.benchmark.pathlevel`; ``sync=truth`` by default, the
oracle's real path is the plan's): ``gyroflow_default`` (the default adaptive zoom: outside the budget where it
needs more) and ``optimal`` with ``method.max_zoom=max_zoom`` (the shipped defaults otherwise), planned as
``fwstab stabilize`` plans them. Per clip and mean: attenuation (dB) and the adaptive zoom's need (max) and
crop (mean ``1 / zoom``); JSON as ``fwstab benchmark paths`` (``out=``, else ``benchmark_oracle.json``).
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np
from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.benchmark.pathlevel import (
    GT_KEYS,
    Planned,
    calm_clips,
    clip_source,
    mean_of,
    path_options,
    plan_clip,
    plan_scores,
    print_table,
    quiet,
    select_clips,
    spec_method,
    write_results,
)
from fwstab.data.clip import Clip
from fwstab.errors import InputError
from fwstab.geometry.rotations import qconj, qmul
from fwstab.methods.optimal import MARGIN_PER_640, crop_constraints
from fwstab.metrics.evaluate import ground_truth_metrics
from fwstab.smoothing.optimal_path import OptimalPathOptions, optimal_path
from fwstab.warp.core import output_lens
from fwstab.warp.zoom import AdaptiveZoom

log = logging.getLogger(__name__)

ROWS = ("gyroflow_default", "optimal", "oracle")


def oracle_path(planned: Planned, max_zoom: float, iterations: int, samples_per_side: int = 12):
    """``(q_virtual (N, 4), unheld frames)``: the best path inside ``max_zoom`` for the planned clip's real path
    (module docstring)."""
    ctx = planned.ctx
    src = ctx.source
    real = ctx.real_path()
    gt = src.clip.gt()
    q_true = gt.true_track().at(real.t, extrapolate=True)
    q_int = gt.intended_track().at(real.t, extrapolate=True)
    target = qmul(qmul(real.q_mid, qconj(q_true)), q_int)
    margin = MARGIN_PER_640 * src.camera.width / 640.0
    lens = output_lens(src.camera, ctx.lens_correction)
    fn = crop_constraints(src.camera, real.q_rows, max_zoom, samples_per_side, margin, lens=lens)
    n = len(real.t)
    o = OptimalPathOptions(
        velocity=1.0, acceleration=0.0, jerk=0.0, follow=0.0, relative=True, window=n, overlap=0, iterations=iterations
    )
    res = optimal_path(real.q_mid, fn, o, target)
    return res.q_virtual, int(np.count_nonzero(res.violation * src.camera.fx > 0.5))


def oracle_scores(clip: Clip, planned: Planned, q_virtual: np.ndarray) -> dict[str, float]:
    """Ground truth of the oracle's path and the default adaptive zoom's need (max) and crop for it."""
    ctx = planned.ctx
    real = ctx.real_path()
    a, b = ctx.frames
    g = ground_truth_metrics(
        clip, {"t": real.t, "q_virtual": q_virtual, "q_real": real.q_mid, "frames": np.arange(a, b)}
    )
    cam = ctx.source.camera
    lens = output_lens(cam, ctx.lens_correction)
    z = AdaptiveZoom().solve(cam, q_virtual, real.q_rows, cam.width, cam.height, float(ctx.source.fps), lens=lens)
    return {
        **{k: float(g[k]) for k in GT_KEYS},
        "need_max": float(np.max(z.required)),
        "crop": float(np.mean(1.0 / z.zoom)),
    }


def benchmark_oracle(cfg: DictConfig) -> dict[str, Any]:
    """Per clip: the oracle beside ``gyroflow_default`` and ``optimal`` (module docstring)."""
    max_zoom, iterations = float(cfg.max_zoom), int(cfg.iterations)
    if not max_zoom >= 1.0 or iterations < 1:
        raise InputError(None, f"need max_zoom >= 1 and iterations >= 1, got {cfg.max_zoom}, {cfg.iterations}")
    opts = path_options(cfg)
    methods = {"gyroflow_default": spec_method("gyroflow_default"), "optimal": spec_method(f"optimal:{max_zoom}")}
    clips, skipped = calm_clips(select_clips(cfg), cfg.max_input_jitter)
    per: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    with quiet("fwstab.stabilize", "fwstab.methods"):
        for clip in clips:
            src = clip_source(clip, str(cfg.sync))
            row: dict[str, Any] = {"clip": clip.id, "category": clip.meta.category}
            planned, memo = None, {}
            for name, method in methods.items():
                planned = plan_clip(src, method, opts, memo=memo)
                row[name] = plan_scores(clip, planned)
            assert planned is not None
            q_v, unheld = oracle_path(planned, max_zoom, iterations)
            row["oracle"] = {**oracle_scores(clip, planned, q_v), "unheld": unheld}
            per.append(row)
            log.info(f"{clip.id}: " + ", ".join(f"{k} {row[k]['attenuation_db']:.2f} dB" for k in ROWS))
    result = {
        "max_zoom": max_zoom,
        "iterations": iterations,
        "sync": str(cfg.sync),
        "clips": per,
        "skipped": skipped,
        "seconds": time.perf_counter() - t0,
        "mean": {k: mean_of(r[k] for r in per) for k in ROWS},
    }
    _print(result)
    write_results(cfg, "benchmark_oracle", result)
    return result


def _print(result: dict[str, Any]) -> None:
    header = ["clip", *(f"{k} {h}" for k in ROWS for h in ("dB", "need")), "oracle unheld"]
    body = [
        [r["clip"], *(r[k][f] for k in ROWS for f in ("attenuation_db", "need_max")), r["oracle"]["unheld"]]
        for r in result["clips"]
    ]
    m = result["mean"]
    unheld = sum(r["oracle"]["unheld"] for r in result["clips"])
    body.append(["mean", *(m[k][f] for k in ROWS for f in ("attenuation_db", "need_max")), unheld])
    title = f"the ground-truth bound inside max_zoom={result['max_zoom']:g} (oracle), sync={result['sync']}"
    print_table(title, header, body)
    gap = m["oracle"]["attenuation_db"] - m["gyroflow_default"]["attenuation_db"]
    log.info(f"oracle - gyroflow_default: {gap:+.2f} dB; oracle - optimal: "
             f"{m['oracle']['attenuation_db'] - m['optimal']['attenuation_db']:+.2f} dB")  # fmt: skip


main = hydra_app("benchmark_oracle")(benchmark_oracle)

if __name__ == "__main__":
    main()

"""``fwstab benchmark sync``: the IMU-video sync's error against the truth, and its cost.

Examples::

    fwstab benchmark sync data=data/synth-long20 window_s=10 pairs=300
    fwstab benchmark sync data=data/synth-bench split=test mode=first_window preset=fast window_s=null pairs=null

``mode=stabilize`` (the default): per synthetic clip, the sync ``fwstab stabilize sync=auto`` runs
(:func:`fwstab.stabilize.api.synced_source` for an IMU method, the gyro trusted: the whole-flight clock when the
video splits into windows, else one window, or a prepared dataset's cached offset where stabilize takes it;
``window_s`` / ``pairs`` as ``sync_window_s`` / ``sync_pairs``). Printed: ``sync ms``, the RMS over the frames
of the true video time of the IMU sample the sync puts at each frame minus the frame's
(:func:`fwstab.benchmark.robustness.sync_error_ms`), its signed mean, the clock model found, and the sync's wall
and CPU seconds (decode, flow, fit).

``mode=first_window``: the single offset over the first ``window_s`` seconds only, DIS ``preset`` at ``width``
px (the rotation fit :func:`fwstab.motion.rotation.clip_flow_rotations` and
:func:`fwstab.motion.sync.estimate_offset`), against the clip's true constant offset; its flow pass's cost.

JSON ``{"settings", "clips": [...], "mean_abs_ms", "max_abs_ms", "mean_signed_ms"}`` (``out=``, else
``benchmark_sync.json`` in the run's folder): per clip ``error_ms`` is the signed error (the mean over frames in
``stabilize`` mode), ``abs_error_ms`` its size (the RMS there).
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import numpy as np
from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.benchmark.pathlevel import print_table, select_clips, write_results
from fwstab.data.clip import Clip
from fwstab.data.source import load_source
from fwstab.errors import InputError
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.prepare import frame_pair_times, working_camera
from fwstab.motion.rotation import clip_flow_rotations
from fwstab.motion.sync import estimate_offset
from fwstab.stabilize.autosync import pair_stride, sync_frames

MODES = ("stabilize", "first_window")

log = logging.getLogger(__name__)

PRESETS = ("ultrafast", "fast", "medium")


def sync_error(clip: Clip, preset: str, width: int, window_s: float | None, pairs: int | None) -> dict[str, Any]:
    """One clip's estimate against its true offset (module docstring)."""
    src = load_source(clip.dir)
    cam = working_camera(src.camera, int(width))
    stop = sync_frames(src, window_s)
    stride = pair_stride(stop, pairs)
    t0, c0 = time.perf_counter(), time.process_time()
    rv, rows = clip_flow_rotations(src.clip, DISFlow(preset=preset), cam, stop=stop, pair_stride=stride)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    s_a, s_b = frame_pair_times(src.clip, rows)
    r = estimate_offset(src.imu, s_a, s_b, rv)
    true = float(clip.gt().time_offset)
    err = (float(r.offset) - true) * 1e3
    return {
        "clip": clip.id,
        "true_offset_ms": true * 1e3,
        "error_ms": err,
        "abs_error_ms": abs(err),
        "confidence": float(r.confidence),
        "frames": int(stop),
        "pair_stride": int(stride),
        "flow_wall_s": wall,
        "flow_cpu_s": cpu,
    }


def stabilize_sync_error(clip: Clip, window_s: float | None, pairs: int | None) -> dict[str, Any]:
    """One clip's ``fwstab stabilize`` sync against its true clock (module docstring, ``mode=stabilize``)."""
    from fwstab.benchmark.pathlevel import spec_method
    from fwstab.benchmark.robustness import sync_errors
    from fwstab.stabilize.api import synced_source
    from fwstab.stabilize.options import StabilizeOptions

    src = load_source(clip.dir)
    opts = StabilizeOptions(sync_window_s=window_s, sync_pairs=pairs, repair="off")
    notes: list[str] = []
    t0, c0 = time.perf_counter(), time.process_time()
    synced, _ = synced_source(src, spec_method("gyroflow_default"), opts, notes)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    err = sync_errors(synced, clip)
    clock = synced.clip.meta.clock
    model = "constant" if clock is None else f"{len(clock.steps)} steps, {clock.drift * 1e6:+.1f} ppm"
    return {
        "clip": clip.id,
        "error_ms": float(np.mean(err) * 1e3) if err.size else math.nan,
        "abs_error_ms": float(np.sqrt(np.mean(err**2)) * 1e3) if err.size else math.nan,
        "clock": model,
        "frames": int(src.n_frames),
        "sync_wall_s": wall,
        "sync_cpu_s": cpu,
    }


def benchmark_sync(cfg: DictConfig) -> dict[str, Any]:
    """The sync's error on every clip (module docstring)."""
    mode = str(cfg.get("mode", "stabilize"))
    if mode not in MODES:
        raise InputError(None, f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if cfg.preset not in PRESETS:
        raise InputError(None, f"preset must be one of {', '.join(PRESETS)}, got {cfg.preset!r}")
    if not int(cfg.width) >= 32:
        raise InputError(None, f"width must be at least 32 px, got {cfg.width}")
    window = None if cfg.window_s is None else float(cfg.window_s)
    pairs = None if cfg.pairs is None else int(cfg.pairs)
    per = []
    for clip in select_clips(cfg):
        if mode == "stabilize":
            r = stabilize_sync_error(clip, window, pairs)
            log.info(f"{clip.id}: {r['abs_error_ms']:.3f} ms RMS ({r['sync_wall_s']:.1f} s, cpu {r['sync_cpu_s']:.1f})")
        else:
            r = sync_error(clip, str(cfg.preset), int(cfg.width), window, pairs)
            log.info(f"{clip.id}: error {r['error_ms']:+.3f} ms ({r['flow_wall_s']:.1f} s, cpu {r['flow_cpu_s']:.1f})")
        per.append(r)
    errs = np.array([r["error_ms"] for r in per])
    sizes = np.array([r["abs_error_ms"] for r in per])
    settings = {"mode": mode, "window_s": window, "pairs": pairs}
    if mode == "first_window":
        settings |= {"preset": str(cfg.preset), "width": int(cfg.width)}
    result = {
        "settings": settings,
        "clips": per,
        "mean_abs_ms": float(np.mean(sizes)),
        "max_abs_ms": float(np.max(sizes)),
        "mean_signed_ms": float(np.mean(errs)),
    }
    if mode == "stabilize":
        keys = ("error_ms", "abs_error_ms", "clock", "frames", "sync_wall_s", "sync_cpu_s")
        header = ["clip", "mean error ms", "RMS ms", "clock", "frames", "sync wall s", "sync cpu s"]
        title = f"fwstab stabilize's sync against the true clock: window {window} s, pairs {pairs}"
    else:
        keys = ("error_ms", "abs_error_ms", "confidence", "frames", "pair_stride", "flow_wall_s", "flow_cpu_s")
        header = ["clip", "error ms", "|error| ms", "confidence", "frames", "stride", "flow wall s", "flow cpu s"]
        title = f"sync error against the truth: DIS {cfg.preset}, {cfg.width} px, window {window} s, pairs {pairs}"
    body = [[r["clip"], *(r[k] for k in keys)] for r in per]
    body.append(["mean", result["mean_signed_ms"], result["mean_abs_ms"], *([None] * (len(keys) - 2))])
    print_table(title, header, body, digits=3)
    log.info(f"mean |error| {result['mean_abs_ms']:.3f} ms, max {result['max_abs_ms']:.3f} ms over {len(per)} clips")
    write_results(cfg, "benchmark_sync", result)
    return result


main = hydra_app("benchmark_sync")(benchmark_sync)

if __name__ == "__main__":
    main()

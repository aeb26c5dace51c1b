"""``fwstab benchmark sync``: the IMU-video sync's offset error against the truth, and the cost of its flow pass.

Examples::

    fwstab benchmark sync data=data/synth-long20 preset=medium window_s=10 pairs=300
    fwstab benchmark sync data=data/synth-bench split=test preset=fast window_s=null pairs=null

Per synthetic clip, the estimate ``fwstab stabilize sync=auto`` makes when nothing is cached
(:mod:`fwstab.stabilize.autosync`): DIS flow (``preset``) at ``width`` px over the first ``window_s`` seconds (null:
the whole video), measuring at most ~``pairs`` frame pairs spread evenly (null: every pair;
:func:`fwstab.stabilize.autosync.pair_stride`), the rotation fit (:func:`fwstab.motion.rotation.
clip_flow_rotations`) and :func:`fwstab.motion.sync.estimate_offset`. Printed: the error against the clip's
true offset (ms, signed and absolute), the confidence, and the flow pass's wall and CPU seconds; the mean and
largest absolute error. JSON ``{"settings", "clips": [...], "mean_abs_ms", "max_abs_ms", "mean_signed_ms"}``
(``out=``, else ``benchmark_sync.json`` in the run's folder).
"""

from __future__ import annotations

import logging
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


def benchmark_sync(cfg: DictConfig) -> dict[str, Any]:
    """The sync's error on every clip (module docstring)."""
    if cfg.preset not in PRESETS:
        raise InputError(None, f"preset must be one of {', '.join(PRESETS)}, got {cfg.preset!r}")
    if not int(cfg.width) >= 32:
        raise InputError(None, f"width must be at least 32 px, got {cfg.width}")
    window = None if cfg.window_s is None else float(cfg.window_s)
    pairs = None if cfg.pairs is None else int(cfg.pairs)
    per = []
    for clip in select_clips(cfg):
        r = sync_error(clip, str(cfg.preset), int(cfg.width), window, pairs)
        per.append(r)
        log.info(f"{clip.id}: error {r['error_ms']:+.3f} ms ({r['flow_wall_s']:.1f} s, cpu {r['flow_cpu_s']:.1f})")
    errs = np.array([r["error_ms"] for r in per])
    settings = {"preset": str(cfg.preset), "width": int(cfg.width), "window_s": window, "pairs": pairs}
    result = {
        "settings": settings,
        "clips": per,
        "mean_abs_ms": float(np.mean(np.abs(errs))),
        "max_abs_ms": float(np.max(np.abs(errs))),
        "mean_signed_ms": float(np.mean(errs)),
    }
    keys = ("error_ms", "abs_error_ms", "confidence", "frames", "pair_stride", "flow_wall_s", "flow_cpu_s")
    header = ["clip", "error ms", "|error| ms", "confidence", "frames", "stride", "flow wall s", "flow cpu s"]
    body = [[r["clip"], *(r[k] for k in keys)] for r in per]
    body.append(["mean", result["mean_signed_ms"], result["mean_abs_ms"], *([None] * 5)])
    title = f"sync error against the truth: DIS {cfg.preset}, {cfg.width} px, window {window} s, pairs {pairs}"
    print_table(title, header, body, digits=3)
    log.info(f"mean |error| {result['mean_abs_ms']:.3f} ms, max {result['max_abs_ms']:.3f} ms over {len(per)} clips")
    write_results(cfg, "benchmark_sync", result)
    return result


main = hydra_app("benchmark_sync")(benchmark_sync)

if __name__ == "__main__":
    main()

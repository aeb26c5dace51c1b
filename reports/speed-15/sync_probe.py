"""Sync accuracy and cost of the frame sources the offset estimate can use:
``python reports/speed-15/sync_probe.py <clip folder> ...`` (synthetic clips: the true offset is in gt/info.yaml).

Per clip and source: DIS flow at 320 px wide over the first ``WINDOW_S`` seconds (as ``sync=auto``), the
rotation fit, :func:`fwstab.motion.sync.estimate_offset`; prints the error against the truth and the
seconds (wall / CPU) of the flow pass. Sources: ``gray`` (``iter_frames(fmt="gray")`` then a resize: the
pre-issue-15 path), ``luma`` (:func:`fwstab.io.video.iter_luma`: the luma plane in place, resized in the
decoding thread). The ``luma-nolf`` rows of the README (H.264's deblocking filter skipped) ran at commit 510a63b,
whose ``iter_luma`` had a ``skip_loop_filter`` option; rejected, it was removed. Environment: ``WINDOW_S`` (10),
``SOURCES`` (comma-separated), ``PRESET`` (the DIS preset, medium), ``PAIR_STRIDE`` (1: every frame pair
estimates the offset; 2: every other one, the flow still computed for all)."""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np
import yaml

from fwstab.data import Clip
from fwstab.io.video import iter_luma
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.prepare import frame_pair_times, working_camera
from fwstab.motion.rotation import flow_rotations
from fwstab.motion.sync import estimate_offset

WINDOW_S = float(os.environ.get("WINDOW_S", "10"))
SOURCES = os.environ.get("SOURCES", "gray,luma").split(",")
PRESET = os.environ.get("PRESET", "medium")  # the DIS preset
STRIDE = int(os.environ.get("PAIR_STRIDE", "1"))  # keep every STRIDE-th frame pair for the estimate

errs: dict[str, list[float]] = {s: [] for s in SOURCES}
for d in sys.argv[1:]:
    clip = Clip.load(d)
    cam = working_camera(clip.camera, 320)
    true = float(yaml.safe_load(open(os.path.join(d, "gt", "info.yaml")))["time_offset_s"])
    stop = min(len(clip.frame_times()), int(math.ceil(WINDOW_S * clip.meta.fps)) + 1)
    line = [os.path.basename(d)]
    for src in SOURCES:
        t0, c0 = time.perf_counter(), time.process_time()
        if src == "gray":
            frames = clip.frames(fmt="gray", stop=stop)
        else:
            frames = iter_luma(clip.video_path, (cam.width, cam.height), stop)
        rv, rows = flow_rotations(frames, DISFlow(preset=PRESET), cam)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        s_a, s_b = frame_pair_times(clip, rows)
        r = estimate_offset(clip.imu(), s_a[::STRIDE], s_b[::STRIDE], rv[::STRIDE])
        err = min(abs(r.offset - true), abs(r.offset + true)) * 1e3
        errs[src].append(err)
        line.append(f"{src} {err:.3f} ms ({wall:.1f} s, cpu {cpu:.1f})")
    print(" | ".join(line), flush=True)
for src, e in errs.items():
    print(f"{src}: mean |error| {np.mean(e):.3f} ms, max {np.max(e):.3f} ms over {len(e)} clips")

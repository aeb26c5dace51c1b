"""The IMU time offset a stabilization uses when none is given (``sync=auto``).

A synthetic or freshly imported clip has ``meta.time_offset = 0`` although its IMU is off by up to hundreds of
milliseconds; warping with that path would add shake instead of removing it. So, unless ``time_offset=`` is
given or ``sync=meta``, the offset comes from (in order): the prepare cache's sync result for this clip
(``<root>/cache/prepare-*/<id>/sync.yaml``, the newest; :mod:`fwstab.data.cache`), else a sync run now (DIS
flow at 320 px wide, :mod:`fwstab.motion.sync`) over the first ``window_s`` seconds of the video (the flow of
a 1080p frame pair costs about as much as its warp and encode; one constant offset needs a few seconds of
motion, not all of a long flight). A result below ``min_confidence`` is reported and not used.
"""

from __future__ import annotations

import math
from dataclasses import replace

import yaml

from fwstab.data.cache import dataset_root_of, prepared_files
from fwstab.data.source import Source
from fwstab.errors import InputError
from fwstab.io.safety import read_text
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.prepare import clip_flow_rotations, frame_pair_times, working_camera
from fwstab.motion.sync import estimate_offset


def cached_offset(src: Source) -> tuple[float, float] | None:
    d = src.clip.dir
    if dataset_root_of(d) is None:
        return None
    found = sorted(prepared_files(d, "sync.yaml"), key=lambda p: p.stat().st_mtime)
    for p in reversed(found):
        s = yaml.safe_load(read_text(p)) or {}
        if "offset" in s and s.get("orientation", src.clip.meta.imu_orientation) == src.clip.meta.imu_orientation:
            return float(s["offset"]), float(s.get("confidence", 0.0))
    return None


def sync_frames(src: Source, window_s: float | None) -> int:
    """How many frames from the start :func:`auto_sync` reads (``window_s`` None: all)."""
    if window_s is None:
        return src.n_frames
    if not float(window_s) > 0:
        raise InputError(None, f"sync_window_s must be positive or null, got {window_s}")
    return min(src.n_frames, int(math.ceil(float(window_s) * float(src.fps))) + 1)


def auto_sync(
    src: Source, notes: list[str], min_confidence: float = 0.3, progress=None, window_s: float | None = None
) -> Source:
    """``src`` with the estimated offset (or unchanged, with a note, when it cannot be trusted); ``window_s``:
    estimate from the first this many seconds (None: the whole video)."""
    got = cached_offset(src)
    how = "from the prepare cache"
    if got is None:
        cam = working_camera(src.camera, 320)
        stop = sync_frames(src, window_s)
        rv, rows = clip_flow_rotations(src.clip, DISFlow(), cam, progress=progress, stop=stop)
        s_a, s_b = frame_pair_times(src.clip, rows)
        try:
            r = estimate_offset(src.imu, s_a, s_b, rv)
        except InputError as err:  # e.g. an IMU log too short to sync: the coverage check reports it next
            notes.append(f"sync skipped ({err.problem}); kept time_offset {src.time_offset} s")
            return src
        span = "" if stop >= src.n_frames else f", first {stop} of {src.n_frames} frames"
        got, how = (r.offset, r.confidence), f"estimated from optical flow{span}"
    offset, conf = got
    if conf < min_confidence:
        notes.append(
            f"sync: offset {offset * 1e3:+.1f} ms {how} has low confidence {conf:.2f}; kept {src.time_offset} s"
            + ("" if "first" not in how else " (sync_window_s=null syncs on the whole video)")
        )
        return src
    notes.append(f"sync: IMU offset {offset * 1e3:+.2f} ms {how} (confidence {conf:.2f})")
    return replace(src, time_offset=float(offset))

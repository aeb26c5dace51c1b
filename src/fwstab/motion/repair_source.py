"""The gyro repair (:mod:`fwstab.motion.repair`) for a whole :class:`~fwstab.data.source.Source`.

:func:`repair_source` detects the log's faults on the video clock (``t_video = t_imu + time_offset``; saturation,
dropouts, holes: :func:`fwstab.imu.faults.detect_faults`; vibration bursts: :func:`~fwstab.imu.faults.
detect_vibration`), measures flow rotations only for the frame pairs it needs (those over and around each fault,
plus ``spread_pairs`` pairs spread over the clip for the bias), repairs, and returns the Source with the repaired
IMU (camera axes, IMU clock again; every original sample keeps its exact timestamp) in both ``Source.imu`` and
its clip's cached ``imu()``, so the gyro methods (``Source.track``) and clip-based ones (the trained model's
windows) integrate the repaired log. A log with no fault in the video comes back as the same Source object and
no frame is decoded.

The flow measurement is one call, ``measure(src, pairs, progress) -> PairRotations`` (default
:func:`measure_pair_rotations`: DIS at a 320 px working width, as the sync; it decodes the clip up to the last
pair it needs), so a ranged decoder can replace it. ``measure_detail`` (e.g. :func:`measure_detail_rotations`,
the flow at :data:`DETAIL_WIDTH` px) measures the few pairs over and around a gap or a vibration burst, where
vision alone carries the rotation, instead; off by default (on the validation clips it gains on dropouts and
bursts what it loses on compressed, blurred video, at twice the time: docs/research/gyro-repair.md). Each gap
and burst is also spanned by a flow from the frame before it to the frame after it (in pieces of at most 15
frames; ``measure_spanning(src, ab (M, 2), progress)``, default :func:`~fwstab.motion.repair_vision.
measure_spanning_rotations`; ``None``: off), whose error does not add up over the frames as the consecutive
pairs' do. ``anchored``: also the flow from each piece's first frame to every frame inside it and from every
frame inside to its last (:func:`~fwstab.motion.repair_vision.anchored_pairs`; ``anchor_max_deg``: only where
the consecutive pairs turn by at most that much, :func:`~fwstab.motion.repair_vision.within_reach`), so each
frame's orientation inside a gap or burst rests on one flow; ``span_frames`` sets the pieces' length.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from fwstab.data.source import Source
from fwstab.geometry.rolling_shutter import mid_row_time
from fwstab.imu.data import ImuData
from fwstab.imu.faults import detect_faults, detect_vibration
from fwstab.motion.prepare import working_camera
from fwstab.motion.repair import PairRotations, RepairConfig, RepairReport, repair_imu
from fwstab.motion.repair_vision import (
    MAX_SPAN_FRAMES,
    TEXTURE_MIN,
    anchored_pairs,
    blank_mask,
    fitted_pairs,
    measure_spanning_rotations,
    spanning_pairs,
    stack_pairs,
    within_reach,
)
from fwstab.motion.rotation import rotation_from_flow

log = logging.getLogger(__name__)

Measure = Callable[[Source, np.ndarray, Callable[[int], None] | None], PairRotations]


#: the flow's working width (px) for the frame pairs over a gap or a burst (docs/research/gyro-repair.md)
DETAIL_WIDTH = 640


def measure_pair_rotations(
    src: Source,
    pairs: np.ndarray,
    progress: Callable[[int], None] | None = None,
    *,
    width: int = 320,
    flow: Any = None,
    step: int = 4,
    texture_min: float = TEXTURE_MIN,
) -> PairRotations:
    """Flow rotations of the frame pairs ``(k, k + 1)`` for ``k`` in ``pairs`` (DIS ``medium`` unless ``flow`` is
    given; frames at ``width`` px; samples every ``step`` px that rest on texture), with their read-out times on
    the video clock (the rows the fit rests on, :mod:`fwstab.motion.rotation`) and :func:`~fwstab.motion.repair.
    pair_sigma` weights. ``progress`` is called with 1 per decoded frame."""
    if flow is None:
        from fwstab.motion.flow.dis import DISFlow

        flow = DISFlow()
    want = np.unique(np.asarray(pairs, dtype=np.int64))
    want = want[(want >= 0) & (want < src.n_frames - 1)]
    cam = working_camera(src.camera, width)
    res = {}
    if want.size:
        wanted = set(want.tolist())
        prev = None
        for i, img in enumerate(src.clip.gray_frames((cam.width, cam.height), int(want[-1]) + 2)):
            if prev is not None and (i - 1) in wanted:
                blank = blank_mask(prev, texture_min)
                res[i - 1] = rotation_from_flow(cam, flow.compute(prev, img), mask=blank, step=step)
            prev = img
            if progress is not None:
                progress(1)
    k = np.array(sorted(res), dtype=np.int64)
    return fitted_pairs(src, cam, k, k + 1, [res[j] for j in k.tolist()])


def measure_detail_rotations(
    src: Source, pairs: np.ndarray, progress: Callable[[int], None] | None = None
) -> PairRotations:
    """:func:`measure_pair_rotations` at :data:`DETAIL_WIDTH`, a ``measure_detail`` for :func:`repair_source` (whose
    default is none: the detail flow is off)."""
    return measure_pair_rotations(src, pairs, progress, width=DETAIL_WIDTH)


def merge_pairs(a: PairRotations, b: PairRotations) -> PairRotations:
    """The pairs of ``a`` and ``b`` in frame order (``b``'s where both measured a frame)."""
    keep = ~np.isin(a.frame, b.frame)
    fields = [np.concatenate([getattr(a, f)[keep], getattr(b, f)]) for f in ("frame", "s_a", "s_b", "rotvec", "sigma")]
    order = np.argsort(fields[0], kind="stable")
    return PairRotations(*(f[order] for f in fields))


def pairs_needed(frame_t: np.ndarray, spans: list[tuple[float, float]], margin: float, spread: int) -> np.ndarray:
    """Frame pairs ``k`` (between mid-row times ``frame_t[k]`` and ``frame_t[k + 1]``) within ``margin`` s plus one
    pair of a span ``[t0, t1]``, and ``spread`` pairs evenly over the clip."""
    n = len(frame_t) - 1
    if n < 1:
        return np.zeros(0, np.int64)
    lo, hi = frame_t[:-1], frame_t[1:]
    dt = float(np.median(np.diff(frame_t)))
    need = np.zeros(n, bool)
    for t0, t1 in spans:
        need |= (hi >= t0 - margin - dt) & (lo <= t1 + margin + dt)
    if spread > 0:
        need[np.unique(np.linspace(0, n - 1, min(spread, n)).round().astype(np.int64))] = True
    return np.flatnonzero(need)


def repair_source(
    src: Source,
    time_offset: float | None = None,
    *,
    config: RepairConfig | None = None,
    measure: Measure = measure_pair_rotations,
    measure_detail: Measure | None = None,
    measure_spanning: Measure | None = measure_spanning_rotations,
    anchored: bool = True,
    span_frames: int = MAX_SPAN_FRAMES,
    anchor_max_deg: float | None = None,
    anchor_sigma_scale: float = 1.0,
    full_scale: float | np.ndarray | None = None,
    always: bool = False,
    spread_pairs: int = 300,
    progress: Callable[[int], None] | None = None,
) -> tuple[Source, RepairReport]:
    """``(source, report)``: ``src`` with its gyro repaired (module docstring), or ``src`` itself when its log has
    no fault inside the video (``always``: estimate and remove the bias even then, measuring the spread pairs).
    ``time_offset``: default ``src.time_offset`` (the sync's); ``full_scale``: the gyro's range (rad/s) when the
    format states it (else saturation is found from the log). The report's :meth:`~RepairReport.summary` and
    :meth:`~RepairReport.warning` lines are logged here."""
    cfg = config or RepairConfig()
    if src.imu is None:
        return src, RepairReport()
    off = float(src.time_offset if time_offset is None else time_offset)
    imu = src.imu
    tv = imu.t + off
    frame_t = mid_row_time(np.asarray(src.t_start, dtype=np.float64), src.camera.height, float(src.readout))
    video = float(frame_t[0]) - cfg.margin_s, float(frame_t[-1]) + cfg.margin_s
    duration = float(src.t_start[-1] - src.t_start[0]) if src.n_frames > 1 else None
    faults = detect_faults(tv, imu.gyro, full_scale, video_duration=duration)
    vib = detect_vibration(tv, imu.gyro, join_s=cfg.burst_join_s)
    spans = [(s.t0, s.t1) for ax in faults.saturated for s in ax]
    spans += [(s.t0, s.t1) for s in (*faults.dropouts, *faults.holes) if s.duration <= cfg.max_bridge_s]
    spans += [(s.t0, s.t1) for s in vib]
    spans = [(a, b) for a, b in spans if b >= video[0] and a <= video[1]]
    if not spans and not always:
        return src, RepairReport(source_index=np.arange(len(imu)))
    want = pairs_needed(frame_t, spans, cfg.margin_s, spread_pairs if (cfg.calibrate or always) else 0)
    blind = [(s.t0, s.t1) for s in (*faults.dropouts, *faults.holes) if s.duration <= cfg.max_bridge_s]
    blind = [(a, b) for a, b in [*blind, *((s.t0, s.t1) for s in vib)] if b >= video[0] and a <= video[1]]
    detail = pairs_needed(frame_t, blind, cfg.margin_s, 0) if measure_detail is not None else np.zeros(0, np.int64)
    pairs = measure(src, np.setdiff1d(want, detail), progress)
    if detail.size:
        pairs = merge_pairs(pairs, measure_detail(src, detail, progress))
    ab = spanning_pairs(frame_t, blind, span_frames)
    exclude = None
    if anchored:
        wide = anchored_pairs(frame_t, blind, span_frames)
        ab = wide if anchor_max_deg is None else within_reach(wide, pairs, anchor_max_deg, keep=ab)
    if measure_spanning is not None and ab.size:
        across = measure_spanning(src, ab, progress)
        if anchored and anchor_sigma_scale != 1.0 and len(across) == len(ab):  # flows from one anchor share its errors
            ends = {tuple(r) for r in spanning_pairs(frame_t, blind, span_frames).tolist()}
            inner = np.array([tuple(r) not in ends for r in ab.tolist()])
            across = replace(across, sigma=np.where(inner, across.sigma * anchor_sigma_scale, across.sigma))
        if anchored and len(across) == len(ab):
            ends = {tuple(r) for r in spanning_pairs(frame_t, blind, span_frames).tolist()}
            exclude = np.r_[np.zeros(len(pairs), bool), [tuple(r) not in ends for r in ab.tolist()]]
        pairs = stack_pairs(pairs, across)
    imu_v = ImuData(tv, imu.gyro, imu.accel)
    fixed, report = repair_imu(imu_v, pairs, faults, vibration=vib, frame_t=frame_t, config=cfg, vouch_exclude=exclude)
    if fixed is imu_v:
        return src, report
    idx = report.source_index
    t = np.where(idx >= 0, imu.t[np.maximum(idx, 0)], fixed.t - off)  # original stamps kept bit for bit
    new = ImuData(t, fixed.gyro, fixed.accel)
    clip = src.clip.with_imu(new)
    name = str(src.imu_path or "imu")
    log.info(f"{name}: {report.summary()}")
    warn = report.warning(name)
    if warn:
        log.warning(warn)
    return replace(src, imu=new, clip=clip), report

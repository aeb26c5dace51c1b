"""``fwstab sync clip=<clip folder>``: the IMU clock against the video's from optical flow, optionally with
the IMU orientation string.

By default (``clock=true``) the offset is estimated over the whole flight (:mod:`fwstab.motion.clock_sync`):
windows spread over the video (every frame and pair with ``sync_window_s=null sync_pairs=null``, the
defaults here; the stabilize app's budget with ``sync_window_s=10 sync_pairs=300``), a constant, drifting or
stepped :class:`~fwstab.imu.clock.ClockModel` fitted to them; it prints the per-window table and plots
offset(t) (windows with error bars, the fitted model, a synthetic clip's truth). A clip shorter than three
windows, or ``clock=false``, gets the single offset of :func:`fwstab.motion.sync.estimate_offset` and the
plot of gyro vs flow-derived rates before/after alignment.

``orientations=true`` first scores the 24 proper orientation strings on every frame pair. ``readout=true``
also fits the rolling-shutter readout time (:mod:`fwstab.motion.readout`: per-band flow rotations against
the gyro, on the video clock), printed with its uncertainty and confidence.

``write_meta=true`` stores the result in the clip's ``meta.yaml`` (rewritten atomically): a constant as
``time_offset``, a drifting or stepped clock as ``clock`` (``time_offset: 0``), the orientation, with
``readout=true`` the readout; nothing else of the clip is touched.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from hydra.utils import instantiate
from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.data.cache import dataset_root_of
from fwstab.data.clip import Clip, read_imu_csv, write_meta
from fwstab.errors import InputError
from fwstab.imu.clock import ClockModel, to_video_clock
from fwstab.imu.faults import detect_faults, fault_warning
from fwstab.io.atomic import atomic_file
from fwstab.io.safety import check_inside
from fwstab.motion.clock_sync import ClockSync, clock_sync
from fwstab.motion.plots import clock_plot, sync_plot
from fwstab.motion.prepare import frame_pair_times, working_camera
from fwstab.motion.readout import ReadoutResult, clip_band_rotations, estimate_readout, readout_summary
from fwstab.motion.rotation import clip_flow_rotations
from fwstab.motion.sync import SyncResult, estimate_offset, estimate_orientation
from fwstab.stabilize.autosync import clock_note
from fwstab.utils.progress import progress_bar

log = logging.getLogger(__name__)


def estimate_clip_readout(clip: Clip, imu, offset: float, flow, cam) -> ReadoutResult:
    """The readout fitted with the offset (:mod:`fwstab.motion.readout`), from per-band flow rotations."""
    with progress_bar(f"optical flow per row band ({clip.id})", clip.n_frames) as advance:
        brv, brows = clip_band_rotations(clip.gray_frames((cam.width, cam.height)), flow, cam, progress=advance)
    return estimate_readout(imu, clip.frame_times().t_start, brv, brows, offset)


def clock(cfg: DictConfig, clip: Clip, imu, flow, cam) -> ClockSync | None:
    """The whole-flight clock (:mod:`fwstab.motion.clock_sync`) within ``sync_window_s`` / ``sync_pairs``
    (null: every frame and pair), or None when the clip is too short to split into windows."""
    ft = clip.frame_times().t_start
    fps = float(clip.video_info().fps or 0) or float(1.0 / np.median(np.diff(ft)))
    win = cfg.get("sync_window_s")
    budget = clip.n_frames if win is None else min(clip.n_frames, int(math.ceil(float(win) * fps)) + 1)
    pairs = None if cfg.get("sync_pairs") is None else int(cfg.sync_pairs)
    with progress_bar(f"optical flow for the clock ({clip.id})", budget) as advance:
        return clock_sync(
            clip.video_path,
            ft,
            clip.meta.readout,
            imu,
            cam,
            flow,
            budget,
            pairs,
            fps,
            advance,
            step=int(cfg.rotation_step),
        )


def sync(cfg: DictConfig) -> SyncResult | ClockSync:
    clip = Clip.load(cfg.clip)
    if cfg.write_meta:  # before anything is computed or written: the meta.yaml to rewrite lies inside its dataset
        root = dataset_root_of(clip.dir)
        check_inside(clip.dir / "meta.yaml", root if root is not None else clip.dir, "the clip's meta.yaml")
    if not clip.has_imu:
        raise InputError(clip.imu_path, "the clip has no IMU log: nothing to synchronize")
    flow = instantiate(cfg.motion.flow)
    cam = working_camera(clip.camera, int(cfg.working_width))
    raw = read_imu_csv(clip.imu_path)  # its own clock, whatever meta.yaml's clock says
    kw = dict(search=tuple(cfg.search_s), coarse_step=float(cfg.coarse_step_s))
    flow_pass = None
    orientation = clip.meta.imu_orientation
    if cfg.orientations:
        flow_pass = _flow_pass(clip, flow, cam, cfg)
        ranked = estimate_orientation(raw, *flow_pass, **kw)
        print("orientation  offset (ms)  confidence  residual (deg/pair)")
        for r in ranked[:5]:
            print(f"{r.orientation:>11}  {r.offset * 1e3:+11.3f}  {r.confidence:10.3f}  {r.rms_residual_deg:.4f}")
        orientation = ranked[0].orientation
    imu = raw.oriented(orientation)
    span = clip.video_span()
    faults = fault_warning(detect_faults(raw.t, raw.gyro, video_duration=span[1] - span[0]), str(clip.imu_path))
    if faults is not None:  # times on the log's clock; fwstab stabilize (repair=auto) repairs them from the video
        log.warning(f"{faults} (the log's clock; fwstab stabilize repairs them from the video, repair=auto)")
    plot = Path(cfg.plot) if cfg.plot else None  # a plot only when asked (nothing written beside the user's files)
    res = clock(cfg, clip, imu, flow, cam) if cfg.get("clock", True) else None
    if res is not None:
        print(res.table())
        print(
            f"{clip.id}: {clock_note(res, float(clip.frame_times().t_start[0]))} ({res.kind}, {res.frames_decoded} "
            f"frames decoded, {res.pairs_measured} pairs measured, orientation {orientation})"
        )
        truth = _truth(clip)
        if plot is not None:
            clock_plot(plot, res, clip.video_span(), title=f"IMU clock: {clip.dir}", truth=truth)
            print(f"plot: {plot}")
        model = res.model
        best = None
    else:
        s_a, s_b, rotvec = flow_pass or _flow_pass(clip, flow, cam, cfg)
        best = estimate_offset(imu, s_a, s_b, rotvec, orientation=orientation, **kw)
        print(
            f"{clip.id}: offset {best.offset * 1e3:+.3f} ms (t_video = t_imu + offset), confidence "
            f"{best.confidence:.3f}, residual {best.rms_residual_deg:.4f} deg per frame pair, "
            f"orientation {best.orientation}, {best.n_pairs} frame pairs"
        )
        if plot is not None:
            sync_plot(plot, imu, s_a, s_b, rotvec, best, before=clip.meta.time_offset, title=f"sync: {clip.dir}")
            print(f"plot: {plot}")
        model = ClockModel.constant(best.offset)
    ro = None
    if cfg.readout:
        mapped = to_video_clock(imu, model)
        ro = estimate_clip_readout(clip, mapped, 0.0, flow, cam)
        print(f"{clip.id}: {readout_summary(ro)} (meta.yaml: {clip.meta.readout * 1e3:.2f} ms)")
        model = replace(model, offsets=tuple(o + ro.offset for o in model.offsets))
    if cfg.write_meta:
        if model.is_constant:
            meta = replace(clip.meta, time_offset=float(model.offsets[0]), imu_orientation=orientation, clock=None)
        else:
            meta = replace(clip.meta, time_offset=0.0, imu_orientation=orientation, clock=model)
        if ro is not None:
            meta = replace(meta, readout=float(ro.readout))
        with atomic_file(clip.dir / "meta.yaml") as tmp:
            write_meta(tmp, meta)
        print(f"updated {clip.dir / 'meta.yaml'}")
    if res is not None:
        return res
    assert best is not None
    return replace(best, offset=float(model.offsets[0]))


def _flow_pass(clip: Clip, flow, cam, cfg: DictConfig):
    """``(s_a, s_b, rotvec)`` of every frame pair of the clip."""
    with progress_bar(f"optical flow for sync ({clip.id})", clip.n_frames) as advance:
        rotvec, rows = clip_flow_rotations(clip, flow, cam, int(cfg.rotation_step), advance)
    s_a, s_b = frame_pair_times(clip, rows)
    return s_a, s_b, rotvec


def _truth(clip: Clip):
    """A synthetic clip's exact IMU-to-video time map (None for other clips)."""
    from fwstab.synth.faults import read_fault_truth

    truth = read_fault_truth(clip.dir)
    if truth is not None:
        return truth.time_map
    if clip.has_gt:
        off = clip.gt().time_offset
        return lambda t: np.asarray(t) + off
    return None


main = hydra_app("sync")(sync)

if __name__ == "__main__":
    main()

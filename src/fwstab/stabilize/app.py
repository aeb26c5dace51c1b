"""``python -m fwstab.stabilize input=<clip dir | video> method=<name> out=<file.mp4>`` (SPEC 5.8, 9).

Examples::

    python -m fwstab.stabilize input=data/synth-small/clips/roll-0000 out=roll.mp4
    python -m fwstab.stabilize input=data/synth-small/clips/roll-0000 method=plain3d warp/zoom=fixed \
        side_by_side=true out=roll-plain3d.mp4
    python -m fwstab.stabilize input=flight.mp4 imu=gyro.csv lens=walksnail.json out=flight-stab.mp4
    python -m fwstab.stabilize input=flight.mp4 method=vidstab out=flight-vidstab.mp4   # needs ffmpeg

**Virtual path.** ``instantiate(cfg.method)`` gives the method object; how it is asked for the path:

1. an object with ``warp_plan(ctx: PlanContext) -> WarpPlan`` gets the whole input (the clip, the IMU track,
   the frame range, the row sampling) and returns the warp's inputs itself -- the hook for methods that need
   more than the orientations, e.g. the trained model (``conf/method/model.yaml``); with ``uses_imu`` true
   (the default) the IMU must cover the frames first, as for any IMU method;
2. an IMU :class:`~fwstab.smoothing.Smoother` (``uses_imu`` true): ``smooth(t, q_real)`` on the frames'
   mid-row times and the gyro-integrated real orientations there (``imu.csv``, ``meta.imu_orientation``,
   ``meta.time_offset``); the warp uses the real orientation of ``warp.rows`` rows per frame (rolling shutter);
3. an IMU-free smoother with ``run(clip, progress) -> FlowPath`` (``flow_only``): its ``warp_inputs``;
4. an external method with ``stabilize_video(...)`` (``vidstab``): runs on its own, our warp is not used.

**Warp and crop.** Every in-house method shares the same warp (:mod:`fwstab.warp`) and zoom policy
(``warp/zoom``: ``adaptive`` keeps the crop inside the source, ``fixed``), so comparisons are fair.

**Outputs.** ``out`` (H.264, the input's frame rate and timestamps, audio remuxed), with ``side_by_side``
also ``<out stem>.sbs<suffix>`` (input | output), with ``path_plot`` ``<out stem>.path.png`` (real and
virtual camera per axis; the intended path too on synthetic clips). Nothing appears at an output path
unless the run completes.

**Bad input** (one line, exit status 2): an IMU that does not cover the video (``allow_partial=true``
stabilizes the covered frames and says so), ``out`` equal to the input, an existing output without
``overwrite=true``, a missing lens for a bare video. A ``meta.yaml`` fps that disagrees with the container
is reported and the container's is used.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, ListConfig, OmegaConf

from fwstab.data.clip import Clip
from fwstab.errors import InputError
from fwstab.geometry.rolling_shutter import mid_row_time
from fwstab.stabilize.pipeline import MAP_RING, EncoderSettings, TranscodeStats, transcode
from fwstab.stabilize.source import Source, load_source
from fwstab.utils.app import hydra_app
from fwstab.utils.progress import progress_bar
from fwstab.warp.backends import prepare_stream, resolve_backend
from fwstab.warp.core import output_K
from fwstab.warp.grid import GridOptions, iter_grids


@dataclass(frozen=True)
class PlanContext:
    """What a ``warp_plan`` method gets: the input, the frames ``[start, stop)`` to stabilize, the source
    rows ``rows (R,)`` (px) the warp samples the real camera at, and a progress callback."""

    source: Source
    frames: tuple[int, int]
    rows: np.ndarray
    progress: Any = None


@dataclass(frozen=True)
class WarpPlan:
    """The warp's inputs for frames ``[start, stop)``: ``q_virtual (N, 4)`` and the real per-row orientations
    ``q_rows (N, R, 4)`` (same world frame; rows as :attr:`PlanContext.rows`); for the plot, the mid-row
    times ``t (N,)`` and the real / virtual paths in a common frame (``plot_intended`` on synthetic clips)."""

    t: np.ndarray
    q_virtual: np.ndarray
    q_rows: np.ndarray
    plot_real: np.ndarray
    plot_virtual: np.ndarray
    plot_intended: np.ndarray | None = None


@dataclass
class StabilizeResult:
    out: Path
    frames: tuple[int, int]
    stats: TranscodeStats | Any
    zoom: np.ndarray | None = None
    plan: WarpPlan | None = None
    path_png: Path | None = None
    notes: list[str] = field(default_factory=list)


def _plain(v: Any) -> Any:
    return OmegaConf.to_container(v, resolve=True) if isinstance(v, (DictConfig, ListConfig)) else v


def _note(notes: list[str], msg: str) -> None:
    notes.append(msg)
    print(f"warning: {msg}", file=sys.stderr)


def derived_outputs(out: Path, side_by_side: bool, path_plot: bool) -> tuple[Path | None, Path | None]:
    """``(<stem>.sbs<suffix>, <stem>.path.png)`` beside ``out`` (None when not asked for)."""
    sbs = out.with_name(f"{out.stem}.sbs{out.suffix or '.mp4'}") if side_by_side else None
    png = out.with_name(f"{out.stem}.path.png") if path_plot else None
    return sbs, png


def check_outputs(video: Path, outs: list[Path | None], overwrite: bool) -> None:
    for o in outs:
        if o is None:
            continue
        if o.resolve() == video.resolve() or (o.exists() and os.path.samefile(o, video)):
            raise InputError(o, "the output path is the input video: choose another out=")
        if o.exists() and not overwrite:
            raise InputError(o, "output exists (pass overwrite=true to replace it)")
        if o.exists() and o.is_dir():
            raise InputError(o, "the output path is a folder")


def plan_path(method: Any, src: Source, frames: tuple[int, int], rows: np.ndarray, progress=None) -> WarpPlan:
    """The warp's inputs from ``method`` (see the module docstring for the four kinds of method)."""
    a, b = frames
    H, ro = src.camera.height, src.readout
    t_mid = mid_row_time(src.t_start[a:b], H, ro)
    if hasattr(method, "warp_plan"):
        return method.warp_plan(PlanContext(src, frames, rows, progress))
    if getattr(method, "uses_imu", True):
        track = src.track(a, b)
        q_rows = track.per_frame_rows(src.t_start[a:b], H, ro, rows)
        q_mid = track.at(t_mid)
        q_v = np.asarray(method.smooth(t_mid, q_mid), dtype=np.float64)
        return WarpPlan(t_mid, q_v, q_rows, q_mid, q_v, _intended(src, t_mid, q_mid))
    if hasattr(method, "run"):
        if frames != (0, src.n_frames):
            raise InputError(None, "an IMU-free method stabilizes whole clips only (no allow_partial)")
        path = method.run(src.clip, progress)
        q_v, q_rows = path.warp_inputs(H, ro, rows)
        return WarpPlan(path.t, q_v, q_rows, path.q_flow, path.q_virtual)
    raise InputError(None, f"method {type(method).__name__} has neither smooth(), run() nor warp_plan()")


def _intended(src: Source, t: np.ndarray, q_real: np.ndarray) -> np.ndarray | None:
    """The synthetic clip's intended path, moved into the IMU track's world frame at the first frame."""
    if not src.clip.has_gt:
        return None
    from fwstab.smoothing.base import qconj, qmul

    gt = src.clip.gt()
    q_true0 = gt.true_track().at(t[:1], extrapolate=True)[0]
    align = qmul(q_real[0], qconj(q_true0))
    return qmul(align[None], gt.intended_track().at(t, extrapolate=True))


def stabilize(cfg: DictConfig, method: Any | None = None) -> StabilizeResult:
    """Stabilize ``cfg.input`` to ``cfg.out`` (see ``conf/stabilize.yaml``); ``method``: an already built
    method object used instead of ``instantiate(cfg.method)`` (from Python)."""
    for key in ("input", "out"):
        if OmegaConf.is_missing(cfg, key) or cfg[key] in (None, ""):
            raise InputError(None, f"{key}=<path> is required")
    out = Path(str(cfg.out))
    method = instantiate(cfg.method) if method is None else method
    sbs, png = derived_outputs(out, bool(cfg.side_by_side), bool(cfg.path_plot))
    notes: list[str] = []
    if hasattr(method, "stabilize_video"):  # an external tool (vidstab): not our warp, no IMU or lens
        inp = Path(str(cfg.input))
        video = Clip.load(inp).video_path if inp.is_dir() else inp
        if not video.is_file():
            raise InputError(video, "input video not found")
        check_outputs(video, [out, sbs], bool(cfg.overwrite))
        stats = method.stabilize_video(
            video, out, _encoder(cfg), overwrite=bool(cfg.overwrite), side_by_side=sbs, audio=bool(cfg.audio)
        )
        if cfg.path_plot:
            _note(notes, f"{type(method).__name__} has no camera path to plot (path_plot skipped)")
        print(f"wrote {out} ({stats.frames} frames, {stats.fps:.1f} fps)")
        return StabilizeResult(out, (0, stats.frames), stats, notes=notes)
    src = load_source(
        cfg.input,
        cfg.imu,
        _plain(cfg.lens),
        cfg.orientation,
        cfg.readout,
        cfg.time_offset,
        need_imu=bool(getattr(method, "uses_imu", True)),
    )
    for n in src.notes:
        _note(notes, n)
    check_outputs(src.video, [out, sbs, png], bool(cfg.overwrite))

    if getattr(method, "uses_imu", True) and src.imu is not None and cfg.time_offset is None and cfg.sync == "auto":
        from fwstab.stabilize.autosync import auto_sync, sync_frames

        window = None if cfg.sync_window_s is None else float(cfg.sync_window_s)
        with progress_bar("gyro-video sync", sync_frames(src, window)) as adv:
            src = auto_sync(src, notes, progress=adv, window_s=window)
        print(notes[-1], file=sys.stderr)
    elif cfg.sync not in ("auto", "meta"):
        raise InputError(None, f"sync must be auto or meta, got {cfg.sync!r}")
    frames = (0, src.n_frames)
    if getattr(method, "uses_imu", True):
        frames = _coverage(src, bool(cfg.allow_partial), cfg.coverage_tolerance, notes)
    out_w, out_h = _output_size(src, cfg.output_size)
    wcfg = cfg.warp
    rows = np.linspace(0.0, src.camera.height - 1.0, max(1, int(wcfg.rows)))
    with progress_bar("estimating the camera path", None) as adv:
        plan = plan_path(method, src, frames, rows, adv)
    zoom_policy = instantiate(wcfg.zoom)
    zoom = np.asarray(
        zoom_policy(src.camera, plan.q_virtual, plan.q_rows, out_w, out_h, float(src.fps)), dtype=np.float64
    )
    bad = int(getattr(zoom_policy, "last_infeasible", 0) or 0)
    if bad:
        _note(notes, f"{bad} frames need more zoom than max_zoom: their crop shows borders")
    K = output_K(src.camera, torch.as_tensor(zoom), out_w, out_h)
    backend, kernel_note = resolve_backend(wcfg.kernel, fixed_point=bool(wcfg.fixed_point), ring=MAP_RING)
    if kernel_note:
        _note(notes, kernel_note)
    grids = iter_grids(
        src.camera, K, plan.q_virtual, plan.q_rows, width=out_w, height=out_h, options=GridOptions.from_config(wcfg)
    )
    maps = prepare_stream(backend, grids)
    a, b = frames
    window = None
    if frames != (0, src.n_frames):
        dt = 1.0 / float(src.fps) if src.fps else 0.0
        window = (float(src.t_start[a]), float(src.t_start[b - 1]) + dt)
    with progress_bar(f"stabilizing {src.video.name} ({type(method).__name__})", b - a) as adv:
        stats = transcode(
            src.video,
            out,
            maps,
            (out_w, out_h),
            frames,
            _encoder(cfg),
            bool(cfg.audio),
            sbs,
            float(cfg.side_by_side_scale),
            bool(cfg.overwrite),
            int(cfg.queue_size),
            adv,
            window,
            None if cfg.opencv_threads is None else int(cfg.opencv_threads),
        )
    for n in stats.notes:
        _note(notes, n)
    if png is not None:
        from fwstab.smoothing.plots import path_plot

        path_plot(
            png,
            plan.t,
            plan.plot_real,
            plan.plot_virtual,
            plan.plot_intended,
            title=f"{src.video.name}: {type(method).__name__}",
        )
    from fwstab.metrics.evaluate import default_path_file, save_virtual_path

    # the camera path beside the video (<stem>.path.npz), for `fwstab.evaluate`'s ground-truth metrics: real
    # and virtual in one world frame (the plot's pair; an IMU-free method's warp input q_virtual is instead a
    # per-frame correction relative to its real camera)
    save_virtual_path(
        default_path_file(out),
        plan.t,
        plan.plot_virtual,
        q_real=plan.plot_real,
        rows=rows,
        q_rows=plan.q_rows,
        frames=np.arange(a, b),
    )
    part = "" if frames == (0, src.n_frames) else f" (frames {a}..{b - 1} of {src.n_frames})"
    print(
        f"wrote {out}: {stats.frames} frames{part} at {stats.fps:.1f} fps, zoom mean {zoom.mean():.3f} "
        f"max {zoom.max():.3f}" + (f"; {sbs}" if sbs else "") + (f"; {png}" if png else "")
    )
    return StabilizeResult(out, frames, stats, zoom, plan, png, notes)


def _encoder(cfg: DictConfig) -> EncoderSettings:
    e = cfg.encoder
    return EncoderSettings(str(e.codec), str(e.preset), int(e.crf), int(e.threads))


def _coverage(src: Source, allow_partial: bool, tolerance, notes: list[str]) -> tuple[int, int]:
    if src.imu is None:
        raise InputError(src.video, "this method needs an IMU log and the input has none (try method=flow_only)")
    a, b = src.covered_frames(None if tolerance is None else float(tolerance))
    if (a, b) == (0, src.n_frames):
        return a, b
    if not allow_partial or b <= a:
        hint = "; pass allow_partial=true to stabilize only the covered frames" if b > a else ""
        raise InputError(src.imu_path, src.coverage_message() + hint)
    _note(notes, f"{src.coverage_message()}: stabilizing only frames {a}..{b - 1} of {src.n_frames} (allow_partial)")
    return a, b


def _output_size(src: Source, size) -> tuple[int, int]:
    if size is None:
        w, h = src.info.width, src.info.height
        if w % 2 or h % 2:
            raise InputError(
                src.video, f"the video is {w}x{h}; 4:2:0 output needs an even size: pass output_size=[w,h]"
            )
        return w, h
    w, h = (int(v) for v in _plain(size))
    if w <= 0 or h <= 0 or w % 2 or h % 2:
        raise InputError(None, f"output_size must be two positive even numbers, got {w}x{h}")
    W, H = src.camera.width, src.camera.height
    if abs(w / h - W / H) > 0.01 * W / H:
        raise InputError(None, f"output_size {w}x{h} must keep the input's aspect ratio ({W}x{H})")
    return w, h


main = hydra_app("stabilize")(stabilize)

"""``stabilize_source(source, method, out, options)``: the library API behind ``fwstab stabilize``.

1. **Input**: a clip folder (SPEC 3) or a bare video with ``options.imu`` and ``options.lens``
   (:func:`fwstab.data.source.load_source`), or an already loaded :class:`~fwstab.data.source.Source`.
2. **Sync** (IMU methods, ``sync="auto"``, no ``time_offset``): the offset from the prepare cache, from the
   method's own preparation (:attr:`~fwstab.methods.contract.Method.prepares_clip`: the model), or
   estimated from optical flow (:mod:`fwstab.stabilize.autosync`; for the model the whole-flight sync's pairs
   are measured in its preparation: one decode for both); then the IMU must cover the frames
   (``allow_partial`` stabilizes the covered ones and says so).
3. **Path**: ``method.plan(ctx)`` (:class:`~fwstab.methods.contract.Method`) gives the virtual camera and the
   real per-row cameras; an :class:`~fwstab.methods.contract.ExternalMethod` (vid.stab) instead writes the
   output itself.
4. **Zoom**: the shared zoom policy; with a zoom limit, a smoother whose path needs more smooths less there
   and is re-run (:mod:`fwstab.stabilize.zoom_limit`, Gyroflow's max-zoom iterations).
   With ``stream_path``, a method with a bounded look-ahead (``method=causal``) instead streams steps 3-5 chunk
   by chunk inside the transcode (:mod:`fwstab.stabilize.stream`: same output, no whole-clip plan first).
5. **Warp**: the shared warp (coarse maps, rolling shutter, lens) streamed through
   decode -> warp -> encode (:mod:`fwstab.stabilize.pipeline`).

**Outputs**: ``out`` (H.264, the input's frame rate and timestamps, audio remuxed), with ``side_by_side``
also ``<out stem>.sbs<suffix>`` (input | output), with ``path_plot`` ``<out stem>.path.png`` (real and
virtual camera per axis; the intended path too on synthetic clips), and ``<out stem>.path.npz`` (the
camera path, for ``fwstab.evaluate``). Nothing appears at an output path unless the run completes.

**Bad input** raises :class:`~fwstab.errors.InputError` (one line in the apps): an IMU that does not cover
the video, ``out`` equal to the input, an existing output without ``overwrite``, a missing lens for a bare
video. A ``meta.yaml`` fps that disagrees with the container is reported and the container's is used.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from concurrent.futures import Future
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from fwstab.data.clip import Clip
from fwstab.data.source import Source, load_source
from fwstab.errors import InputError
from fwstab.io.atomic import OutputSet
from fwstab.io.safety import check_not_inputs, check_video_suffix
from fwstab.methods.contract import ExternalJob, ExternalMethod, Method, PlanContext, WarpPlan, require_method
from fwstab.methods.horizon import check_lock, plan_levelled
from fwstab.smoothing.base import PathStream
from fwstab.stabilize.faults import repaired
from fwstab.stabilize.options import INPUT_KEYS, StabilizeOptions
from fwstab.stabilize.outputs import (
    check_outputs,
    derived_outputs,
    draw_path_plot,
    draw_path_plot_beside,
    run_inputs,
)
from fwstab.stabilize.pipeline import MAP_RING, TranscodeStats, transcode
from fwstab.stabilize.stream import Lock, path_stream, streamed_grids
from fwstab.stabilize.sync_checks import shake_check
from fwstab.stabilize.zoom_limit import ZoomFit, fit_zoom_limit, guard_zoom, toward_real
from fwstab.utils.progress import progress_bar
from fwstab.utils.ranges import frame_ranges
from fwstab.warp.backends import prepare_stream, resolve_backend, resolve_kernel
from fwstab.warp.core import output_K, output_lens
from fwstab.warp.grid import CoarseGrid, GridOptions, iter_grids
from fwstab.warp.zoom import AdaptiveZoom, FixedZoom, ZoomPolicy
from fwstab.warp.zoom_stream import FixedZoomStream, ZoomStream

log = logging.getLogger(__name__)


@dataclass
class StabilizeResult:
    out: Path
    frames: tuple[int, int]
    stats: TranscodeStats | Any
    zoom: np.ndarray | None = None
    plan: WarpPlan | None = None
    path_png: Path | None = None
    notes: list[str] = field(default_factory=list)
    #: s, the IMU offset the warp used (``t_video = t_imu + time_offset``); None: no IMU (IMU-free method)
    time_offset: float | None = None
    #: the estimated offset's confidence (0..1); None: the offset was given, read from meta.yaml, or not needed
    sync_confidence: float | None = None


def _note(notes: list[str], msg: str) -> None:
    notes.append(msg)
    log.warning(msg)


def stabilize_source(
    source: str | os.PathLike[str] | Source,
    method: Method | ExternalMethod,
    out: str | os.PathLike[str],
    options: StabilizeOptions | None = None,
) -> StabilizeResult:
    """Stabilize ``source`` with ``method`` into ``out`` (see the module docstring). ``source``: a clip folder
    or a video (described further by the options' input keys), or a loaded :class:`Source` (then those keys
    must be unset; with ``sync="auto"`` its IMU offset is still estimated, ``sync="meta"`` keeps it)."""
    opts = StabilizeOptions() if options is None else options
    out = Path(out)
    check_video_suffix(out)
    resolve_kernel(opts.warp.kernel)  # a typo is refused before anything slow (sync, path)
    opts.encoder.check()  # a codec or option FFmpeg refuses, before any frame is decoded
    sbs, png = derived_outputs(out, opts.side_by_side, opts.path_plot)
    check_lock(require_method(method), opts.horizon_lock, opts.pitch_lock)  # before anything slow
    if isinstance(method, ExternalMethod):
        return _external(source, method, out, sbs, opts)
    notes: list[str] = []
    src = _load(source, opts, method.uses_imu)
    for n in src.notes:
        _note(notes, n)
    npz = out.with_name(f"{out.stem}.path.npz")
    inputs = run_inputs(source, src, opts, method)
    check_outputs(src.video, [out, sbs, png], opts.overwrite, inputs)
    check_not_inputs([npz], inputs)
    with OutputSet([out, sbs, png, npz]) as outs:  # claimed now, written together at the end
        given = method.scratch  # a caller's own folder stays; else the method's temporaries go beside the output
        method.scratch = given if given is not None else outs.scratch()
        try:
            return _stabilize(src, method, out, sbs, png, npz, opts, notes, outs)
        finally:
            method.scratch = given


def _stabilize(src, method, out, sbs, png, npz, opts, notes, outs) -> StabilizeResult:
    out_w, out_h = output_size(src, opts.output_size)
    src, frames = synced_source(src, method, opts, notes)
    ctx = plan_context(src, frames, opts)
    staged_sbs = outs.stage(sbs) if sbs is not None else None
    plot: Future | None = None
    job = _Job(outs.stage(out), staged_sbs, (out_w, out_h), opts, method.name, notes)
    stream = None
    if opts.stream_path:
        stream = path_stream(method, _zoom_policy(opts), float(opts.horizon_lock), float(opts.pitch_lock))
        if stream is None:
            _note(
                notes,
                f"stream_path: {method.name} with this zoom cannot be streamed (it needs the whole clip: a "
                "forward-backward smoother or a whole-clip solve); planned on the whole clip",
            )
    if stream is not None:
        plan, zoom, stats = _warp_streamed(ctx, stream, job)
    else:
        with progress_bar("estimating the camera path", None) as adv:
            ctx = replace(ctx, progress=adv)
            fit = plan_with_zoom(method, ctx, (out_w, out_h), opts)
        note = fit.note(method.name, float(getattr(opts.warp.zoom, "max_zoom", 0.0) or 0.0))
        if note:
            _note(notes, note)
        plan = fit.plan
        if png is not None:  # the plan is final: the plot is drawn beside the transcode
            plot = outs.writer(draw_path_plot_beside(outs.stage(png), src, method.name, plan))
        zoom, stats = _warp(src, plan, fit, frames, job)
    if method.uses_imu and src.flow_pairs is not None:  # the gyro path against what the video itself shows
        said = shake_check(*src.flow_pairs, plan.plot_real, plan.plot_virtual, frames[0])
        if said is not None:
            _note(notes, said)
    if plot is not None:
        plot.result()  # (raises what the plot raised)
    elif png is not None:
        draw_path_plot(outs.stage(png), src, method.name, plan)
    _save_path(outs.stage(npz), plan, ctx.rows, frames)
    outs.commit()
    a, b = frames
    part = "" if frames == (0, src.n_frames) else f" (frames {a}..{b - 1} of {src.n_frames})"
    log.info(
        f"wrote {out}: {stats.frames} frames{part} at {stats.fps:.1f} fps, zoom mean {zoom.mean():.3f} "
        f"max {zoom.max():.3f}" + (f"; {sbs}" if sbs else "") + (f"; {png}" if png else "")
    )
    offset, conf = (src.time_offset, src.sync_confidence) if method.uses_imu else (None, None)
    return StabilizeResult(out, frames, stats, zoom, plan, png, notes, offset, conf)


def synced_source(
    src: Source, method: Method, opts: StabilizeOptions, notes: list[str]
) -> tuple[Source, tuple[int, int]]:
    """Step 2 for an IMU method: ``(src, frames)`` after the refusal of an in-camera stabilized video, the sync
    (unless ``opts`` give the offset or ``sync="meta"``: then only an unknown orientation or readout is
    estimated) and the IMU's coverage of the frames (a few missing frames bridged, ``allow_partial``'s span);
    an IMU-free method gets ``src`` and all its frames. The run's messages are appended to ``notes``."""
    frames = (0, src.n_frames)
    if not method.uses_imu:
        return src, frames
    eis = src.in_camera_stabilization
    if eis not in (None, "off") and not opts.allow_eis:
        raise InputError(
            src.video,
            f"the file's metadata says in-camera stabilization was on ({eis}): its frames no longer follow "
            "the gyro. Record with it off, or use method=flow_only; allow_eis=true goes on anyway",
        )
    known = opts.time_offset is not None or opts.sync != "auto"
    if src.imu is not None and (not known or not src.orientation_known or not src.readout_known):
        src = _auto_sync(src, opts, notes, offset_known=known, method=method)
    if src.imu is not None and opts.repair != "off":
        src = repaired(src, notes)
    return _coverage(src, opts.allow_partial, opts.coverage_tolerance, notes)


def plan_context(src: Source, frames: tuple[int, int], opts: StabilizeOptions) -> PlanContext:
    """The :class:`PlanContext` of ``frames``: ``opts.warp.rows`` source rows spread over the frame height, the
    warp's lens correction."""
    rows = np.linspace(0.0, src.camera.height - 1.0, max(1, int(opts.warp.rows)))
    return PlanContext(src, frames, rows, lens_correction=float(opts.warp.lens_correction))


def _load(source: Any, opts: StabilizeOptions, need_imu: bool) -> Source:
    if isinstance(source, Source):
        given = [k for k in INPUT_KEYS if getattr(opts, k) is not None]
        if given:
            raise InputError(
                source.video, f"a loaded Source carries its own {', '.join(given)}: drop them from the options"
            )
        return source
    return load_source(
        source,
        imu=opts.imu,
        lens=opts.lens,
        orientation=opts.orientation,
        readout=opts.readout,
        time_offset=opts.time_offset,
        need_imu=need_imu,
        frames=opts.frames,
    )


def _external(source: Any, method: ExternalMethod, out: Path, sbs: Path | None, opts: StabilizeOptions):
    """An external tool: not our warp, no IMU or lens."""
    notes: list[str] = []
    if isinstance(source, Source):
        video = source.video
    else:
        inp = Path(source)
        video = Clip.load(inp).video_path if inp.is_dir() else inp
    if not video.is_file():
        raise InputError(video, "input video not found")
    check_outputs(video, [out, sbs], opts.overwrite, run_inputs(source, None, opts, method))
    stats = method.stabilize_video(ExternalJob(video, out, opts.encoder, opts.overwrite, sbs, opts.audio))
    if opts.path_plot:
        _note(notes, f"{method.name} has no camera path to plot (path_plot skipped)")
    log.info(f"wrote {out} ({stats.frames} frames, {stats.fps:.1f} fps)")
    return StabilizeResult(out, (0, stats.frames), stats, notes=notes)


def _auto_sync(
    src: Source, opts: StabilizeOptions, notes: list[str], offset_known: bool = False, method: Method | None = None
) -> Source:
    from fwstab.stabilize.autosync import auto_sync, splits, sync_frames

    window = None if opts.sync_window_s is None else float(opts.sync_window_s)
    pairs = None if opts.sync_pairs is None else int(opts.sync_pairs)
    prepared = measured = None
    whole = not offset_known and src.orientation_known and src.readout_known and splits(src, window, pairs)
    if method is not None and method.prepares_clip and not offset_known and src.orientation_known and not whole:
        if src.readout_known:  # the method's own sync replaces the flow pass (a readout fit needs it)
            with progress_bar(f"preparing {src.video.name} for {method.name}", src.n_frames) as adv:
                got = method.prepared_sync(src, adv, window, pairs)
            prepared = lambda: got  # noqa: E731
    merge = whole and method is not None and method.prepares_clip  # its preparation measures the sync's pairs
    label = f"gyro-video sync, preparing {src.video.name} for {method.name}" if merge else "gyro-video sync"
    try:
        with progress_bar(label, src.n_frames if merge else sync_frames(src, window)) as adv:
            if merge:
                measured = lambda p, step, cam, b: method.prepared_pairs(src, p, step, cam, b, adv)  # noqa: E731
            src = auto_sync(
                src,
                notes,
                progress=adv,
                window_s=window,
                allow_eis=opts.allow_eis,
                offset_known=offset_known,
                max_pairs=pairs,
                prepared=prepared,
                measured=measured,
            )
    except InputError as err:
        if err.path is not None or src.imu_path is None:
            raise
        raise InputError(src.imu_path, err.problem) from None  # the sync's problem is the log's: name it
    return src


def _zoom_policy(opts: StabilizeOptions) -> ZoomPolicy:
    return AdaptiveZoom() if opts.warp.zoom is None else opts.warp.zoom


def plan_with_zoom(method: Method, ctx: PlanContext, size: tuple[int, int], opts: StabilizeOptions) -> ZoomFit:
    """Steps 3-4 on the whole of ``ctx.frames``: ``method``'s plan levelled by the options' horizon / pitch lock
    (:func:`~fwstab.methods.horizon.plan_levelled`), the zoom guard of a plan with a fallback path, then its
    zoom at the output ``size`` after the zoom limit's re-plans where the method can smooth less
    (:mod:`fwstab.stabilize.zoom_limit`); the final plan is the fit's ``plan``."""
    src = ctx.source
    lock = (float(opts.horizon_lock), float(opts.pitch_lock))
    plan = plan_levelled(method, ctx, *lock)
    replan = None
    if method.limits_smoothing:
        replan = lambda c: plan_levelled(method, replace(ctx, smoothing_limit=c), *lock)  # noqa: E731
    elif method.uses_imu:  # any other IMU method: its correction scaled toward the real camera
        replan = lambda c: toward_real(plan, ctx.rows, src.camera.height, c)  # noqa: E731
    lens = output_lens(src.camera, float(opts.warp.lens_correction))  # the range was checked by WarpOptions
    policy, guarded = _zoom_policy(opts), 0
    if isinstance(policy, AdaptiveZoom):  # the model: its residual never needs more zoom than its prior
        plan, guarded = guard_zoom(plan, policy, src.camera, size, float(src.fps), lens)
    fit = fit_zoom_limit(plan, replan, policy, src.camera, size, float(src.fps), lens)
    return replace(fit, guarded=guarded)


@dataclass(frozen=True)
class _Job:
    """What the transcode of a run writes, and how: the outputs, the output size, the options, the method's
    label for the progress bar, and the run's notes (appended to)."""

    out: Path
    sbs: Path | None
    size: tuple[int, int]
    opts: StabilizeOptions
    label: str
    notes: list[str]


def _warp(src: Source, plan: WarpPlan, fit: ZoomFit, frames: tuple[int, int], job: _Job):
    """Coarse maps and the streaming transcode of ``frames`` at the zoom :func:`plan_with_zoom` found:
    ``(zoom, TranscodeStats)``."""
    w, (out_w, out_h) = job.opts.warp, job.size
    lens = output_lens(src.camera, float(w.lens_correction))
    idx = np.flatnonzero(fit.infeasible).astype(np.int64)
    limit = getattr(_zoom_policy(job.opts), "max_zoom", None)
    _zoom_note(job.notes, len(idx), idx + frames[0], limit)
    zoom = fit.zoom
    K = output_K(src.camera, np.asarray(zoom, dtype=np.float64), out_w, out_h)
    opt = GridOptions.from_config(w)
    grids = iter_grids(src.camera, K, plan.q_virtual, plan.q_rows, width=out_w, height=out_h, options=opt, lens=lens)
    return zoom, _transcode(src, grids, frames, job)


def _warp_streamed(ctx: PlanContext, stream: PathStream, job: _Job) -> tuple[WarpPlan, np.ndarray, TranscodeStats]:
    """The streaming path (:mod:`fwstab.stabilize.stream`): plan, zoom and maps inside the transcode."""
    src, policy, opts = ctx.source, _zoom_policy(job.opts), job.opts
    lens = output_lens(src.camera, float(opts.warp.lens_correction))
    zs: ZoomStream | FixedZoomStream
    if isinstance(policy, FixedZoom):
        zs = FixedZoomStream(policy)
    else:
        zs = ZoomStream(policy, src.camera, job.size[0], job.size[1], float(src.fps), lens)  # type: ignore[arg-type]
    lock = Lock(float(opts.horizon_lock), float(opts.pitch_lock))
    grids, got = streamed_grids(ctx, stream, zs, job.size, GridOptions.from_config(opts.warp), lens, lock=lock)
    stats = _transcode(src, grids, ctx.frames, job)
    idx = np.asarray(zs.infeasible, dtype=np.int64)
    _zoom_note(job.notes, len(idx), idx + ctx.frames[0], getattr(policy, "max_zoom", None))
    return got.plan(ctx), got.zooms(), stats


def _zoom_note(notes: list[str], bad: int, idx: np.ndarray, limit: float | None) -> None:
    if bad:
        which = f" (frames {frame_ranges(idx)})" if idx.size else ""
        name = "max_zoom" if limit is None else f"max_zoom={limit:g}"
        _note(notes, f"{bad} frames{which} need more zoom than {name}: their crop shows borders")


def _transcode(src: Source, grids: Iterable[CoarseGrid], frames: tuple[int, int], job: _Job) -> TranscodeStats:
    """The streaming transcode of ``frames`` with the warps of ``grids`` (pulled by the maps stage)."""
    opts, w = job.opts, job.opts.warp
    backend, kernel_note = resolve_backend(w.kernel, fixed_point=bool(w.fixed_point), ring=MAP_RING)
    if kernel_note:
        _note(job.notes, kernel_note)
    maps = prepare_stream(backend, grids)
    a, b = frames
    window = None
    if frames != (0, src.n_frames):
        dt = 1.0 / float(src.fps) if src.fps else 0.0
        window = (float(src.t_start[a]), float(src.t_start[b - 1]) + dt)
    with progress_bar(f"stabilizing {src.video.name} ({job.label})", b - a) as adv:
        stats = transcode(
            src.video,
            job.out,
            maps,
            out_size=job.size,
            frames=frames,
            encoder=opts.encoder,
            audio=opts.audio,
            side_by_side=job.sbs,
            side_by_side_scale=float(opts.side_by_side_scale),
            overwrite=True,  # the staged files of the run's OutputSet (existing outputs were checked)
            queue_size=int(opts.queue_size),
            progress=adv,
            audio_window=window,
            opencv_threads=None if opts.opencv_threads is None else int(opts.opencv_threads),
            torch_threads=None if opts.torch_threads is None else int(opts.torch_threads),
        )
    for n in stats.notes:
        _note(job.notes, n)
    return stats


def _save_path(npz: Path, plan: WarpPlan, rows: np.ndarray, frames: tuple[int, int]) -> None:
    """The camera path beside the video (``<stem>.path.npz``) for ``fwstab.evaluate``'s ground-truth metrics:
    real and virtual in one world frame (the plot's pair; an IMU-free method's warp input ``q_virtual`` is
    instead a per-frame correction relative to its real camera)."""
    from fwstab.metrics.evaluate import save_virtual_path

    a, b = frames
    save_virtual_path(
        npz,
        plan.t,
        plan.plot_virtual,
        q_real=plan.plot_real,
        rows=rows,
        q_rows=plan.q_rows,
        frames=np.arange(a, b),
    )


#: a log that misses at most this many frames at either end (after the sync) is bridged: the edge
#: orientation is held over them, with a warning naming the frames
BRIDGE_FRAMES = 3


def _coverage(src: Source, allow_partial: bool, tolerance, notes: list[str]) -> tuple[Source, tuple[int, int]]:
    """Judged on the video clock, after the offset is known: full coverage, a bridged gap of a few frames,
    ``allow_partial``'s covered span, or an error that says how to proceed."""
    if src.imu is None:
        raise InputError(src.video, "this method needs an IMU log and the input has none (try method=flow_only)")
    a, b = src.covered_frames(None if tolerance is None else float(tolerance))
    if (a, b) == (0, src.n_frames):
        return src, (a, b)
    if tolerance is None:
        bridged, gap = src.bridged(BRIDGE_FRAMES)
        if gap:
            shown = ", ".join(map(str, gap))
            _note(notes, f"{src.imu_path}: the IMU log misses frame(s) {shown}: the edge orientation is held there")
            return bridged, (0, src.n_frames)
    if not allow_partial or b <= a:
        hint = "; or pass allow_partial=true to stabilize only the covered frames" if b > a else ""
        raise InputError(src.imu_path, src.coverage_message() + hint)
    _note(notes, f"{src.coverage_message()}: stabilizing only frames {a}..{b - 1} of {src.n_frames} (allow_partial)")
    return src, (a, b)


def output_size(src: Source, size) -> tuple[int, int]:
    """The output ``(width, height)``: ``size`` checked (even, the input's aspect), or the input's own."""
    if size is None:
        w, h = src.info.width, src.info.height
        if w % 2 or h % 2:
            raise InputError(
                src.video, f"the video is {w}x{h}; 4:2:0 output needs an even size: pass output_size=[w,h]"
            )
        return w, h
    w, h = (int(v) for v in size)
    if w <= 0 or h <= 0 or w % 2 or h % 2:
        raise InputError(None, f"output_size must be two positive even numbers, got {w}x{h}")
    W, H = src.camera.width, src.camera.height
    if abs(w / h - W / H) > 0.01 * W / H:
        raise InputError(None, f"output_size {w}x{h} must keep the input's aspect ratio ({W}x{H})")
    return w, h

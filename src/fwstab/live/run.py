"""The live loop: each frame's real camera from the IMU as it arrives, its virtual camera ``L`` frames later,
warped by the stabilize warp and encoded at once.

Threads (PyAV's decode and encode, the warp kernel and OpenCV release the GIL, so they overlap):

1. **decode** (:class:`~fwstab.live.video.FrameReader`): frames with their start time and arrival;
2. the **IMU** reader(s) (:mod:`fwstab.live.imu`, :mod:`fwstab.live.replay`) into the buffer;
3. **warp** (:class:`~fwstab.live.warper.Warper`): per frame, waits for the IMU to cover its last row (at most
   ``imu_wait_s`` after the frame's arrival; then, as inside a gap of the log, the flow bridges it:
   :mod:`fwstab.live.bridge`, else the last orientation is held; counted), integrates, looks up
   its mid row and sampled rows through the offset in use (:mod:`fwstab.live.sync`), pushes them into the live
   path (:mod:`fwstab.live.path`), and for each frame made final (``L`` behind) computes its coarse grid at the
   fixed zoom (:func:`fwstab.warp.grid.iter_grids`, one frame per batch) and warps its 4:2:0 planes with the
   shared backend (:mod:`fwstab.warp.backends`: the native kernel where built); for a path that reads the video
   (``method=model``: :mod:`fwstab.live.model`, the network's work per frame) the warps run in a thread of their
   own beside it;
4. the calling thread **encodes** and muxes each warped frame (:class:`~fwstab.live.video.LiveOutput`) and
   records its latency (:mod:`fwstab.live.stats`), refreshing the status line.

The source ending or stalling flushes the last ``L`` frames (the path's end) and closes the output; so do
Ctrl-C and SIGTERM (the apps turn SIGTERM into :class:`~fwstab.errors.Terminated`): the frames already warped
are encoded, the file finalised, and the interruption re-raised to the caller after the result is logged.
"""

from __future__ import annotations

import logging
import queue
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from fwstab.errors import InputError, Terminated
from fwstab.geometry.camera import CameraModel
from fwstab.io.encoder import EncoderSettings
from fwstab.live.bridge import BridgeOptions
from fwstab.live.crop import CropKeeper, KeptPath
from fwstab.live.imu import ImuBuffer, Reader
from fwstab.live.path import AdaptivePath, CropBudget, LivePath, PlainPath
from fwstab.live.stats import LiveStats, StatusLine
from fwstab.live.sync import LiveSync, SyncOptions
from fwstab.live.video import FrameReader, LiveOutput
from fwstab.live.warper import END, Warper
from fwstab.smoothing.base import PathStream
from fwstab.smoothing.causal import Causal
from fwstab.warp.core import output_lens

log = logging.getLogger(__name__)
PATHS = ("adaptive", "plain")
CROPS = ("keeper", "clamp")


@dataclass(frozen=True)
class LiveOptions:
    """See ``conf/live.yaml`` for each key."""

    zoom: float = 1.15
    path: str = "adaptive"
    speed_ref: float = 3.0
    speed_tau: float = 0.5
    pull: float = 1.0
    safety: float = 0.9
    crop: str = "keeper"
    anchor_tau: float = 0.25
    keep_share: float = 1.0
    release_s: float = 0.6
    imu_wait_s: float = 0.02
    imu_bridge: bool = True
    rows: int = 17
    kernel: str = "auto"
    map_step: int | str = "auto"
    map_sparse: int | str = "auto"
    lens_correction: float = 1.0
    model_lookahead: int | None = None
    overwrite: bool = False
    status: bool | None = None
    path_file: bool = True
    out_sdp: str | None = None
    encoder: EncoderSettings = field(default_factory=lambda: EncoderSettings(preset="ultrafast", crf=20))
    sync: SyncOptions = field(default_factory=SyncOptions)
    bridge: BridgeOptions = field(default_factory=BridgeOptions)

    def __post_init__(self) -> None:
        if self.path not in PATHS:
            raise InputError(None, f"path must be one of {', '.join(PATHS)}, got {self.path!r}")
        if not isinstance(self.zoom, int | float) or not 1.0 <= float(self.zoom) <= 3.0:
            raise InputError(None, f"zoom must be a number in [1, 3], got {self.zoom!r}")
        if not 0.0 < float(self.pull) <= 1.0 or not 0.0 < float(self.safety) <= 1.0:
            raise InputError(None, "pull and safety must be in (0, 1]")
        if self.crop not in CROPS:
            raise InputError(None, f"crop must be one of {', '.join(CROPS)}, got {self.crop!r}")
        if not 0.0 < float(self.keep_share) <= 1.0 or float(self.release_s) < 0 or float(self.anchor_tau) < 0:
            raise InputError(None, "keep_share must be in (0, 1], release_s and anchor_tau >= 0")


@dataclass
class LiveFeed:
    """What the loop reads: the source container and its reader's settings, the lens, the IMU buffer with its
    reader threads, and the IMU offset to start from (``t_video = t_imu + offset``)."""

    container: Any
    camera: CameraModel
    readout: float
    buffer: ImuBuffer
    readers: list[Reader]
    time_offset: float = 0.0
    times: Any = None  # a replayed file's frame start times
    realtime: bool = False
    clock0: float | None = None
    name: str = "source"
    stall_s: float = 2.0


@dataclass
class LiveResult:
    out: Any
    stats: LiveStats
    imu: Any
    path: Any
    held: int
    bridged: int
    t: np.ndarray
    q_real: np.ndarray
    q_virtual: np.ndarray
    offsets: np.ndarray
    sync: list[tuple[float, float, float]]
    bridge_s: tuple[float, float] = (0.0, 0.0)  # the bridge's CPU and wall-clock seconds
    orientation: str | None = "XYZ"  # the IMU's axes at the end (None: orientation=auto, still not known)
    orientation_pending: int = 0  # frames output unstabilized while the orientation was not known

    def summary(self) -> dict[str, Any]:
        s = self.stats.summary()
        s.update(
            imu=self.imu.line(),
            imu_held_frames=self.held,
            orientation=self.orientation,
            orientation_pending_frames=self.orientation_pending,
            imu_bridged_frames=self.bridged,
            bridge_cpu_ms_per_frame=self.bridge_s[0] / max(self.bridged, 1) * 1e3,
            bridge_wall_ms_per_frame=self.bridge_s[1] / max(self.bridged, 1) * 1e3,
            path_pulled=self.path.pulled,
            path_outside=self.path.outside,
            offset_ms=[float(self.offsets[0] * 1e3), float(self.offsets[-1] * 1e3)] if len(self.offsets) else [],
        )
        return s


def live_path(stream: PathStream | None, opts: LiveOptions, budget: CropBudget) -> LivePath:
    """``opts.path``'s live path: ``plain`` = the method's own stream; ``adaptive``, kept inside the crop:
    ``crop=keeper`` the method's own stream through a :class:`~fwstab.live.crop.CropKeeper`; ``crop=clamp`` the
    :class:`~fwstab.smoothing.causal.Causal` method's time constant and look-ahead in an
    :class:`~fwstab.live.path.AdaptivePath` (its own state feedback and output pull)."""
    if stream is None:
        raise InputError(None, "live needs a method with a bounded look-ahead (method=causal)")
    if opts.path == "plain":
        return PlainPath(stream, budget)
    if opts.crop == "keeper":
        return KeptPath(PlainPath(stream), CropKeeper.of(opts, budget, int(stream.lookahead)))
    tau = getattr(stream, "time_constant", None)
    if tau is None:
        raise InputError(None, "path=adaptive crop=clamp takes method=causal's time_constant and lookahead")
    return AdaptivePath(float(tau), int(stream.lookahead), opts.speed_ref, opts.speed_tau, budget, opts.pull)


def causal_stream(time_constant: float, lookahead: int) -> PathStream:
    return Causal(time_constant, lookahead).stream()


def run_live(
    feed: LiveFeed,
    stream: PathStream | None,
    out: str,
    opts: LiveOptions,
    output_size: tuple[int, int] | None = None,
    model: Any = None,
) -> LiveResult:
    """Stabilize ``feed`` into ``out`` with the live path of ``stream`` (module docstring); ``model``: a
    ``method=model`` instead (:mod:`fwstab.live.model`: the network frame by frame, ``opts.model_lookahead``)."""
    vs = feed.container.streams.video[0]
    rate = vs.average_rate or vs.guessed_rate or Fraction(30)
    fps = float(rate)
    cam = feed.camera
    cc = vs.codec_context
    if (cc.width, cc.height) != (cam.width, cam.height):
        raise InputError(feed.name, f"the lens is for {cam.width}x{cam.height} but the video is {cc.width}x{cc.height}")
    size = output_size or (cam.width, cam.height)
    if size[0] % 2 or size[1] % 2:
        raise InputError(feed.name, f"the video is {size[0]}x{size[1]}; 4:2:0 output needs an even size")
    rows = np.linspace(0.0, cam.height - 1.0, max(2, int(opts.rows)))
    budget = CropBudget(
        cam,
        float(opts.zoom),
        size[0],
        size[1],
        rows,
        output_lens(cam, float(opts.lens_correction)),
        safety=float(opts.safety),
    )
    if not budget.fits_still:
        log.warning(f"zoom {opts.zoom:g}: even a still camera's crop leaves the source (a larger zoom keeps it in)")
    if model is not None:
        from fwstab.live.model import model_path  # torch: only for the model

        path: LivePath = model_path(model, cam, feed.readout, budget, opts)
    else:
        path = live_path(stream, opts, budget)
    stats = LiveStats(fps, path.lookahead)
    pix_fmt = "yuvj420p" if (cc.format and cc.format.name == "yuvj420p") else "yuv420p"
    output = LiveOutput(out, size[0], size[1], rate, vs.time_base, pix_fmt, opts.encoder, opts.overwrite)
    if output.sdp is not None:
        _tell_sdp(output.sdp, opts.out_sdp, out)
    sync, auto_orientation = None, feed.buffer.orientation is None
    if auto_orientation and opts.sync.mode != "auto":
        raise InputError(None, "orientation=auto is chosen by the start-up sync: it needs sync.mode=auto")
    if opts.sync.mode == "auto":
        sync = LiveSync(opts.sync, cam, feed.readout, feed.time_offset, auto_orientation=auto_orientation)
    if feed.realtime and feed.clock0 is None:
        feed.clock0 = time.monotonic() + 0.05
    reader = FrameReader(
        feed.container,
        times=feed.times,
        realtime=feed.realtime,
        clock0=feed.clock0,
        readout=feed.readout,
        name=feed.name,
    )
    warper = Warper(feed, reader, path, opts, stats, sync, size)
    if warper.note:
        log.warning(warper.note)
    interrupted: BaseException | None = None

    def bridged() -> int:
        return warper.bridge.frames if warper.bridge is not None else 0

    def line() -> str:
        med, p99 = stats.recent()
        fin = time.monotonic() - stats.started
        return (
            f"live: {stats.frames_out} frames, {stats.frames_out / max(fin, 1e-9):.1f} fps, latency median "
            f"{med * 1e3:.1f} ms p99 {p99 * 1e3:.1f} ms (budget {stats.budget_s * 1e3:.0f}); IMU "
            f"{feed.buffer.counts.line()}, held {warper.track.held}, bridged {bridged()}; "
            f"offset {warper.offset * 1e3:.1f} ms{orient()}"
        )

    def orient() -> str:
        if not auto_orientation:
            return ""
        o = warper.track.orientation
        return f"; orientation {o} (auto)" if o is not None else f"; orientation pending ({warper.track.pending})"

    threads = [*feed.readers, *([sync] if sync else []), reader, warper]
    stats.started, stats.cpu0 = time.monotonic(), time.process_time()
    try:
        for th in threads:
            th.start()
        with StatusLine(line, opts.status) as status:
            last = 0.0
            try:
                while True:
                    try:
                        item = warper.out.get(timeout=0.1)
                    except queue.Empty:
                        continue
                    if item is END:
                        break
                    fr, frame = item
                    output.write(frame)
                    stats.add(time.monotonic() - fr.arrival)
                    now = time.monotonic()
                    if now - last > 0.25:
                        status.update()
                        last = now
            except (KeyboardInterrupt, Terminated) as err:
                interrupted = err
                stats.end = f"interrupted ({'SIGINT' if isinstance(err, KeyboardInterrupt) else 'SIGTERM'})"
                reader.stop()
                warper.stopping.set()
                _drain(warper, output, stats)
    finally:
        for th in (reader, sync, *feed.readers):
            if th is not None:
                th.stop()
        warper.stopping.set()
        stats.ended, stats.cpu_s = time.monotonic(), time.process_time() - stats.cpu0
        path_out = output.close()
        for th in (reader, warper):
            if th.ident is not None:  # a signal can land while the threads start
                th.join(timeout=2.0)
    if interrupted is None:
        stats.end = reader.end
    if warper.error is not None and interrupted is None:
        raise warper.error
    if reader.end.startswith("error") and interrupted is None:
        log.warning(f"{feed.name}: the source failed ({reader.end[7:]}); the output ends there")
    if reader.end == "stall":
        log.warning(f"{feed.name}: no frame for {feed.stall_s:g} s: the stream is taken as ended")
    stats.offsets = warper.offsets
    res = LiveResult(
        path_out if path_out is not None else out,
        stats,
        feed.buffer.counts,
        path.counts,
        warper.track.held,
        warper.bridge.frames if warper.bridge is not None else 0,
        np.asarray(warper.t[: len(warper.q_virtual)]),
        np.asarray(warper.q_real[: len(warper.q_virtual)]).reshape(-1, 4),
        np.asarray(warper.q_virtual).reshape(-1, 4),
        np.asarray(warper.offsets[: len(warper.q_virtual)]),
        list(sync.estimates) if sync is not None else [],
        (warper.bridge.cpu_s, warper.bridge.wall_s) if warper.bridge is not None else (0.0, 0.0),
        warper.track.orientation,
        warper.track.pending,
    )
    if interrupted is not None:
        interrupted.live_result = res  # type: ignore[attr-defined]  # the caller reports it, then re-raises
        raise interrupted
    return res


def _drain(warper: Warper, output: LiveOutput, stats: LiveStats) -> None:
    """Encode the frames already warped (after an interruption)."""
    while True:
        try:
            item = warper.out.get_nowait()
        except queue.Empty:
            return
        if item is END:
            return
        fr, frame = item
        output.write(frame)
        stats.add(time.monotonic() - fr.arrival)


def _tell_sdp(sdp: str, path: str | None, out: str) -> None:
    """The RTP output's session description: written to ``out_sdp`` (atomically), else logged."""
    if path:
        from fwstab.io.atomic import write_text_atomic

        write_text_atomic(path, sdp)
        log.info(f"{out}: H.264 over RTP; receivers open its session description {path}")
    else:
        log.info(f"{out}: H.264 over RTP; its session description (out_sdp= writes it to a file): {sdp!r}")

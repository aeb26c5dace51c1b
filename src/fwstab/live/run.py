"""The live loop: each frame's real camera from the IMU as it arrives, its virtual camera ``L`` frames later,
warped by the stabilize warp and encoded at once.

Threads (PyAV's decode and encode, the warp kernel and OpenCV release the GIL, so they overlap):

1. **decode** (:class:`~fwstab.live.video.FrameReader`): frames with their start time and arrival;
2. the **IMU** reader(s) (:mod:`fwstab.live.imu`, :mod:`fwstab.live.replay`) into the buffer;
3. **warp**: per frame, waits for the IMU to cover its last row (at most ``imu_wait_s`` after the frame's
   arrival; then the last orientation is held, counted), integrates, looks up its mid row and sampled rows
   through the offset in use (:mod:`fwstab.live.sync`), pushes them into the live path
   (:mod:`fwstab.live.path`), and for each frame made final (``L`` behind) computes its coarse grid at the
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
import threading
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from fwstab.errors import InputError, Terminated
from fwstab.geometry.camera import CameraModel
from fwstab.io.encoder import EncoderSettings
from fwstab.io.video import plane_views
from fwstab.live.crop import CropKeeper, KeptPath
from fwstab.live.imu import ImuBuffer, Reader
from fwstab.live.path import AdaptivePath, CropBudget, LivePath, PlainPath
from fwstab.live.stats import LiveStats, StatusLine
from fwstab.live.sync import LiveSync, SyncOptions
from fwstab.live.track import LiveTrack
from fwstab.live.video import FrameReader, LiveOutput
from fwstab.smoothing.base import PathStream
from fwstab.smoothing.causal import Causal
from fwstab.warp.backends import resolve_backend
from fwstab.warp.core import output_K, output_lens
from fwstab.warp.grid import GridOptions, iter_grids

log = logging.getLogger(__name__)
_END = object()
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
    rows: int = 17
    kernel: str = "auto"
    map_step: int | str = "auto"
    map_sparse: int | str = "auto"
    lens_correction: float = 1.0
    model_lookahead: int | None = None
    overwrite: bool = False
    status: bool | None = None
    path_file: bool = True
    encoder: EncoderSettings = field(default_factory=lambda: EncoderSettings(preset="ultrafast", crf=20))
    sync: SyncOptions = field(default_factory=SyncOptions)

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
    t: np.ndarray
    q_real: np.ndarray
    q_virtual: np.ndarray
    offsets: np.ndarray
    sync: list[tuple[float, float, float]]

    def summary(self) -> dict[str, Any]:
        s = self.stats.summary()
        s.update(
            imu=self.imu.line(),
            imu_held_frames=self.held,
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


class _Warper(threading.Thread):
    def __init__(
        self,
        feed: LiveFeed,
        reader: FrameReader,
        path: LivePath,
        opts: LiveOptions,
        stats: LiveStats,
        sync: LiveSync | None,
        size: tuple[int, int],
    ) -> None:
        super().__init__(name="warp", daemon=True)
        self.feed, self.reader, self.path, self.opts, self.stats, self.sync = feed, reader, path, opts, stats, sync
        self.out: queue.Queue = queue.Queue(maxsize=8)
        self.stopping = threading.Event()
        self.error: BaseException | None = None
        cam = feed.camera
        self.size = size
        self.rows = np.linspace(0.0, cam.height - 1.0, max(2, int(opts.rows)))
        self.track = LiveTrack(feed.buffer)
        self.K = output_K(cam, np.array([float(opts.zoom)]), *size)
        self.lens = output_lens(cam, float(opts.lens_correction))
        self.backend, self.note = resolve_backend(opts.kernel)
        opt = lambda v: None if v is None or str(v) == "auto" else int(v)  # noqa: E731
        self.grid_opts = GridOptions(step=opt(opts.map_step), sparse=opt(opts.map_sparse), batch=1)
        self.offset = float(feed.time_offset)
        self.t: list[float] = []
        self.q_real: list[np.ndarray] = []
        self.q_virtual: list[np.ndarray] = []
        self.offsets: list[float] = []
        self._imu_quiet_said = False
        self.stage: queue.Queue | None = None

    def _put(self, item: Any, q: queue.Queue | None = None) -> None:
        q = self.out if q is None else q
        while not self.stopping.is_set():
            try:
                q.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    def run(self) -> None:
        stage = None
        if getattr(self.path, "reads_video", False):  # the network's path: the warps in a thread of their own
            self.stage = queue.Queue(maxsize=4)
            stage = threading.Thread(target=self._stage, name="warp stage", daemon=True)
            stage.start()
        try:
            self._loop()
        except BaseException as err:  # handed to the encoder thread
            self.error = err
        finally:
            if stage is None:
                self._put(_END)
            else:
                self._put(_END, self.stage)
                stage.join()

    def _stage(self) -> None:
        """The warps of a path that reads the video (:class:`~fwstab.live.model.ModelPath`), beside it: the
        network's next frame overlaps this one's warp."""
        while not self.stopping.is_set():
            try:
                item = self.stage.get(timeout=0.1)
            except queue.Empty:
                continue
            if item is _END:
                break
            if self.error is None:  # after an error: the frames still queued are dropped, the loop ends
                try:
                    self._warp_now(*item)
                except BaseException as err:  # handed to the encoder thread
                    self.error = err
        self._put(_END)

    def _loop(self) -> None:
        pending: list[tuple[Any, np.ndarray, np.ndarray]] = []
        ro, H = self.feed.readout, self.feed.camera.height
        while not self.stopping.is_set() and self.error is None:
            try:
                fr = self.reader.q.get(timeout=0.1)
            except queue.Empty:
                continue
            if fr is None:
                break
            self.stats.frames_in += 1
            if self.sync is not None:
                self.offset = self.sync.offset_for(fr.t)
                self.sync.frame(fr.t, plane_views(fr.frame)[0])
            self.path.see(fr.frame, fr.t, self.track, self.offset)  # (the model's flow starts while the IMU comes)
            need = fr.t + ro - self.offset  # the last row, IMU clock
            buf = self.feed.buffer
            if not buf.covers(need) and not buf.closed:
                now = time.monotonic()  # (a loop running late still gives the IMU a moment: its thread may lag too)
                buf.wait_for(need, max(fr.arrival + self.opts.imu_wait_s - now, min(0.002, self.opts.imu_wait_s)))
            self.track.extend_to(need)
            t_mid, q_mid, q_rows, held = self.track.frame(fr.t, H, ro, self.rows, self.offset)
            if held and buf.closed and not self._imu_quiet_said:
                self._imu_quiet_said = True
                log.warning(f"{buf.name}: the IMU feed ended; the last orientation is held from frame {fr.index}")
            if self.sync is not None and self.sync.due(fr.t):
                t_imu = fr.t - self.offset
                w = self.sync.opts.window_s + self.sync.opts.search_s
                self.sync.request(fr.t, self.track.recent(t_imu - w, t_imu + 1.0))
            self.track.prune(need - (self.sync.opts.window_s + 2.0 if self.sync else 1.0))
            pending.append((fr, q_mid, q_rows))
            self.t.append(t_mid)
            self.q_real.append(q_mid)
            self.offsets.append(self.offset)
            for v in self.path.push(t_mid, q_mid, q_rows):
                self._warp(pending.pop(0), v)
        if not self.stopping.is_set() and self.error is None:
            for v in self.path.finish():
                self._warp(pending.pop(0), v)

    def _warp(self, item: tuple[Any, np.ndarray, np.ndarray], q_v: np.ndarray) -> None:
        self.q_virtual.append(q_v)
        if self.stage is not None:
            self._put((item, q_v), self.stage)
        else:
            self._warp_now(item, q_v)

    def _warp_now(self, item: tuple[Any, np.ndarray, np.ndarray], q_v: np.ndarray) -> None:
        fr, _, q_rows = item
        w, h = self.size
        grid = next(
            iter_grids(
                self.feed.camera,
                self.K,
                q_v[None],
                q_rows[None],
                width=w,
                height=h,
                options=self.grid_opts,
                lens=self.lens,
            )
        )
        prepared = self.backend.prepare(grid)
        src = fr.frame
        import av

        out = av.VideoFrame(w, h, src.format.name)
        out.pts, out.time_base = src.pts, src.time_base
        border = (0, 128, 128) if src.format.name == "yuvj420p" else (16, 128, 128)
        self.backend.warp_yuv420(plane_views(src), prepared, out=plane_views(out), border=border)
        self._put((fr, out))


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
    sync = None
    if opts.sync.mode == "auto":
        sync = LiveSync(opts.sync, cam, feed.readout, feed.time_offset)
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
    warper = _Warper(feed, reader, path, opts, stats, sync, size)
    if warper.note:
        log.warning(warper.note)
    interrupted: BaseException | None = None

    def line() -> str:
        med, p99 = stats.recent()
        fin = time.monotonic() - stats.started
        return (
            f"live: {stats.frames_out} frames, {stats.frames_out / max(fin, 1e-9):.1f} fps, latency median "
            f"{med * 1e3:.1f} ms p99 {p99 * 1e3:.1f} ms (budget {stats.budget_s * 1e3:.0f}); IMU "
            f"{feed.buffer.counts.line()}, held {warper.track.held}; offset {warper.offset * 1e3:.1f} ms"
        )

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
                    if item is _END:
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
        np.asarray(warper.t[: len(warper.q_virtual)]),
        np.asarray(warper.q_real[: len(warper.q_virtual)]).reshape(-1, 4),
        np.asarray(warper.q_virtual).reshape(-1, 4),
        np.asarray(warper.offsets[: len(warper.q_virtual)]),
        list(sync.estimates) if sync is not None else [],
    )
    if interrupted is not None:
        interrupted.live_result = res  # type: ignore[attr-defined]  # the caller reports it, then re-raises
        raise interrupted
    return res


def _drain(warper: _Warper, output: LiveOutput, stats: LiveStats) -> None:
    """Encode the frames already warped (after an interruption)."""
    while True:
        try:
            item = warper.out.get_nowait()
        except queue.Empty:
            return
        if item is _END:
            return
        fr, frame = item
        output.write(frame)
        stats.add(time.monotonic() - fr.arrival)

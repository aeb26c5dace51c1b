"""The live loop's warp thread: per frame the real camera from the IMU track (:mod:`fwstab.live.track`), the
offset in use (:mod:`fwstab.live.sync`), the live path, and each final frame's warp (module docstring of
:mod:`fwstab.live.run`, step 3)."""

from __future__ import annotations

import logging
import queue
import threading
import time
from typing import Any

import numpy as np

from fwstab.io.video import plane_views
from fwstab.live.bridge import FlowBridge
from fwstab.live.path import LivePath
from fwstab.live.stats import LiveStats
from fwstab.live.sync import LiveSync
from fwstab.live.track import LiveTrack
from fwstab.live.video import FrameReader
from fwstab.warp.backends import resolve_backend
from fwstab.warp.core import output_K, output_lens
from fwstab.warp.grid import GridOptions, iter_grids

log = logging.getLogger(__name__)
#: the end of the warped frames
END = object()


class Warper(threading.Thread):
    """The warp thread (:mod:`fwstab.live.run`'s step 3): frames from ``reader`` to :attr:`out` as ``(frame,
    warped frame)``, then :data:`END`; an error is kept in :attr:`error` (the encoder thread raises it).
    ``feed``: the run's :class:`~fwstab.live.run.LiveFeed`, ``opts`` its :class:`~fwstab.live.run.LiveOptions`."""

    def __init__(
        self,
        feed: Any,
        reader: FrameReader,
        path: LivePath,
        opts: Any,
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
        self.bridge = None
        if opts.imu_bridge:  # IMU gaps bridged from the optical flow (fwstab.live.bridge)
            self.bridge = FlowBridge(cam, feed.readout, opts.bridge)
        self.track = LiveTrack(feed.buffer, gap_s=float(opts.bridge.gap_s) if opts.imu_bridge else None)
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
        self._prev: Any = None  # the last frame (its gray image is made only if the next one is bridged)
        self._quiet: Any = None  # the IMU buffer's window when the last frame was bridged: no new sample, no wait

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
                self._put(END)
            else:
                self._put(END, self.stage)
                stage.join()

    def _stage(self) -> None:
        """The warps of a path that reads the video (:class:`~fwstab.live.model.ModelPath`), beside it: the
        network's next frame overlaps this one's warp."""
        while not self.stopping.is_set():
            try:
                item = self.stage.get(timeout=0.1)
            except queue.Empty:
                continue
            if item is END:
                break
            if self.error is None:  # after an error: the frames still queued are dropped, the loop ends
                try:
                    self._warp_now(*item)
                except BaseException as err:  # handed to the encoder thread
                    self.error = err
        self._put(END)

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
                chosen = self.sync.orientation  # (read before the offset: the sync sets the offset first)
                self.offset = self.sync.offset_for(fr.t)
                if chosen is not None and self.feed.buffer.orientation is None:  # orientation=auto: now known
                    self.feed.buffer.set_orientation(chosen)
                self.sync.frame(fr.t, plane_views(fr.frame)[0])
            self.path.see(fr.frame, fr.t, self.track, self.offset)  # (the model's flow starts while the IMU comes)
            need = fr.t + ro - self.offset  # the last row, IMU clock
            buf = self.feed.buffer
            if not buf.covers(need) and not buf.closed:
                now = time.monotonic()  # (a loop running late still gives the IMU a moment: its thread may lag too)
                wait = self.opts.imu_wait_s
                if self._quiet is not None and buf.window() == self._quiet:  # bridging, and still no sample
                    wait = 0.0
                buf.wait_for(need, max(fr.arrival + wait - now, min(0.002, self.opts.imu_wait_s)))
            self.track.extend_to(need)
            if self.track.orientation_pending:  # a still camera until the orientation is known: no bridging
                self.track.settle(need)
                self._prev = fr  # (the first frame after the switch may be bridged from this one)
            elif self.bridge is not None:
                bridged = self.bridge.frame(self.track, self._prev, fr, self.offset, need)
                self._prev, self._quiet = fr, (buf.window() if bridged else None)
            t_mid, q_mid, q_rows, held = self.track.frame(fr.t, H, ro, self.rows, self.offset)
            if held and buf.closed and self.track.waiting is None and not self._imu_quiet_said:
                self._imu_quiet_said = True
                log.warning(f"{buf.name}: the IMU feed ended; the last orientation is held from frame {fr.index}")
            if self.sync is not None and self.sync.due(fr.t):
                t_imu = fr.t - self.offset
                w = self.sync.opts.window_s + self.sync.opts.search_s
                raw = self.track.orientation_pending  # (the IMU's own axes: the orientation search)
                self.sync.request(fr.t, self.track.recent(t_imu - w, t_imu + 1.0), raw=raw)
            self.track.prune(need - (self.sync.opts.window_s + 2.0 if self.sync else 1.0))
            pending.append((fr, q_mid, q_rows))
            self.t.append(t_mid)
            self.q_real.append(q_mid)
            self.offsets.append(self.offset)
            for v in self.path.push(t_mid, q_mid, q_rows):
                self._warp(pending.pop(0), v)
        if self.bridge is not None:
            self.bridge.finish()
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

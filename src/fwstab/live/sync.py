"""The live IMU time offset: a short sync at start-up, then tracked on a sliding window (clock drift).

``sync=auto``: a thread measures frame-pair rotations from optical flow as frames arrive (DIS on the luma
plane at ``width`` px, every ``stride``-th pair; :func:`fwstab.motion.rotation.rotation_from_flow`), and the
live loop hands it the IMU's recent rates when an estimate is due. After ``startup_s`` of video the offset is
searched over ``initial ± search_s`` (:func:`fwstab.motion.sync.estimate_offset`); then every ``every_s`` over
the last ``window_s`` within ``± track_s`` of the offset in use. An estimate below ``min_confidence`` is kept
out (counted; the first at start-up also warned about once: a wrong ``orientation`` or a still camera); the
frame pairs across a gap of the IMU (bridged or held by the live loop) are left out of an estimate. Each
estimate holds for its window's middle; a line through the last few gives the offset now
(a drifting clock followed without the window's lag). The loop moves the offset it uses toward it at most
``slew`` seconds per second of video (the first estimate at once), so the path sees no jump.
``orientation=auto`` (the IMU's axes unknown: ``auto_orientation``): the start-up search is over the 24 proper
orientations too (:func:`fwstab.motion.orientation.choose_orientation` on the IMU's own axes, each within
``initial ± search_s``); when it is clear, :attr:`LiveSync.orientation` is set with the offset (the live loop
hands it to the buffer: :mod:`fwstab.live.track` re-maps its samples); when it cannot tell, one warning, and it
is retried at every estimate due (the output stays unstabilized until then).
``sync=config``: the offset of the config (or the replayed clip's ``meta.yaml``) throughout.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections import deque
from dataclasses import dataclass, replace

import cv2
import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel
from fwstab.imu.data import ImuData
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.orientation import choose_orientation
from fwstab.motion.prepare import working_camera
from fwstab.motion.rotation import rotation_from_flow
from fwstab.motion.sync import estimate_offset

log = logging.getLogger(__name__)

#: estimates the drift line is fitted to, and the largest drift it follows (s per s)
DRIFT_FIT = 4
MAX_DRIFT = 0.01


@dataclass(frozen=True)
class SyncOptions:
    mode: str = "config"  # config | auto
    startup_s: float = 2.0
    search_s: float = 0.3
    every_s: float = 2.0
    window_s: float = 4.0
    track_s: float = 0.03
    slew: float = 0.005  # s per s of video (5000 ppm: far beyond any clock's drift)
    min_confidence: float = 0.5
    width: int = 320
    stride: int = 2

    def __post_init__(self) -> None:
        if self.mode not in ("config", "auto"):
            raise InputError(None, f"sync must be config or auto, got {self.mode!r}")


def clear_of_gaps(imu: ImuData, s_a: np.ndarray, s_b: np.ndarray, search: tuple[float, float]) -> np.ndarray:
    """The frame pairs (video clock) whose gyro span misses every gap of ``imu`` (a step over 4 median steps
    and 10 ms) for every offset in ``search``: across a gap the gyro's integral is the rate interpolated over
    it, not the motion the flow saw."""
    steps = np.diff(imu.t)
    big = np.flatnonzero(steps > max(4.0 * float(np.median(steps)), 0.01)) if len(steps) else np.empty(0, int)
    keep = np.ones(len(s_a), bool)
    for k in big:
        keep &= (s_b - search[0] <= imu.t[k]) | (s_a - search[1] >= imu.t[k + 1])
    return keep


class LiveSync(threading.Thread):
    """The sync thread (module docstring). The live loop calls :meth:`frame` with every frame's luma plane,
    :meth:`due` / :meth:`request` when an estimate is due, and reads :meth:`offset_for` per frame."""

    def __init__(
        self, opts: SyncOptions, camera: CameraModel, readout: float, initial: float, auto_orientation: bool = False
    ) -> None:
        super().__init__(name="sync", daemon=True)
        self.auto_orientation = bool(auto_orientation)
        self.orientation: str | None = None  # auto_orientation: the one chosen (None: not yet)
        self.orientation_note = ""
        self.undecided = 0  # orientation searches that could not tell
        self.opts, self.readout = opts, float(readout)
        self.cam = working_camera(camera, opts.width)
        self.target = self.used = float(initial)
        self.initial = float(initial)
        self.estimates: list[tuple[float, float, float]] = []  # (its window's middle, offset, confidence)
        self.rejected = 0
        self._frames: queue.Queue = queue.Queue(maxsize=8)
        self._jobs: queue.Queue = queue.Queue(maxsize=1)
        self._pairs: deque = deque()  # (s_a, s_b, rotvec)
        self._prev: tuple[float, np.ndarray] | None = None
        self._n = 0
        self._first: float | None = None
        self._next_due: float | None = None
        self._last_t: float | None = None
        self.stopping = threading.Event()
        self.skipped = 0  # frames the flow had no time for

    # ------------------------------------------------------------------ the live loop's side
    def frame(self, t_start: float, luma: np.ndarray) -> None:
        if self._first is None:
            self._first = t_start
            self._next_due = t_start + self.opts.startup_s
        self._n += 1
        if (self._n - 1) % self.opts.stride > 1:
            return
        small = cv2.resize(luma, (self.cam.width, self.cam.height), interpolation=cv2.INTER_AREA)
        try:
            self._frames.put_nowait((self._n - 1, t_start, small))
        except queue.Full:
            self.skipped += 1

    def due(self, t_video: float) -> bool:
        return self._next_due is not None and t_video >= self._next_due and self._jobs.empty()

    def request(self, t_video: float, imu: ImuData | None, raw: bool = False) -> None:
        """Estimate now (in the thread) from the pairs so far and ``imu`` (camera axes, IMU clock; ``raw``: the
        IMU's own axes, for the orientation search)."""
        self._next_due = t_video + self.opts.every_s
        if imu is None or raw != (self.auto_orientation and self.orientation is None):
            return  # (the rates in other axes than the estimate needs: the switch has not reached the track yet)
        wide = not self.estimates
        c = self.initial if wide else self.used
        span = self.opts.search_s if wide else self.opts.track_s
        try:
            self._jobs.put_nowait((imu, (c - span, c + span), t_video))
        except queue.Full:
            pass

    def target_at(self, t_video: float) -> float:
        """The offset the estimates say for ``t_video``: a line through the last few (each at its window's middle:
        a drifting clock is followed without the window's lag), or the last one."""
        est = self.estimates[-DRIFT_FIT:]
        if len(est) < 3:
            return self.target
        t, o = np.array([e[0] for e in est]), np.array([e[1] for e in est])
        rate, _ = np.polyfit(t - t[-1], o, 1)
        rate = float(np.clip(rate, -MAX_DRIFT, MAX_DRIFT))
        return float(o.mean() + rate * (t_video - t.mean()))

    def offset_for(self, t_video: float) -> float:
        """The offset to use at the frame ``t_video``: :meth:`target_at` approached at the slew rate."""
        if self._last_t is not None and self.estimates:
            step = self.opts.slew * max(0.0, t_video - self._last_t)
            self.used += float(np.clip(self.target_at(t_video) - self.used, -step, step))
        self._last_t = t_video
        return self.used

    # ------------------------------------------------------------------ the thread
    def run(self) -> None:
        flow = DISFlow(preset="ultrafast")
        while not self.stopping.is_set():
            try:
                job = self._jobs.get_nowait()
            except queue.Empty:
                job = None
            if job is not None:
                self._estimate(*job)
                continue
            try:
                i, t, img = self._frames.get(timeout=0.05)
            except queue.Empty:
                continue
            prev, self._prev = self._prev, (i, t, img)
            if prev is None or prev[0] != i - 1 or prev[0] % self.opts.stride:
                continue
            r = rotation_from_flow(self.cam, flow.compute(prev[2], img), step=4)
            if not np.isfinite(r.rotvec).all():
                continue
            h = self.cam.height
            self._pairs.append((prev[1] + r.row_a / h * self.readout, t + r.row_b / h * self.readout, r.rotvec))
            while self._pairs and self._pairs[0][1] < t - self.opts.window_s:
                self._pairs.popleft()

    def _estimate(self, imu: ImuData, search: tuple[float, float], t_video: float) -> None:
        pairs = list(self._pairs)
        if len(pairs) < 10:
            return
        s_a = np.array([p[0] for p in pairs])
        s_b = np.array([p[1] for p in pairs])
        rv = np.array([p[2] for p in pairs])
        keep = clear_of_gaps(imu, s_a, s_b, search)
        if keep.sum() < 10:
            return
        s_a, s_b, rv = s_a[keep], s_b[keep], rv[keep]
        if self.auto_orientation and self.orientation is None:
            self._estimate_orientation(imu, s_a, s_b, rv, search)
            return
        try:
            res = estimate_offset(imu, s_a, s_b, rv, search=search, coarse_step=0.001)
        except InputError:
            return
        self._accept(res, s_a, s_b)

    def _estimate_orientation(self, raw: ImuData, s_a, s_b, rv, search: tuple[float, float]) -> None:
        """The start-up search over the orientations (module docstring): the offset first, then the orientation."""
        try:  # (24 searches at 5 ms steps, each refined; the chosen one's offset then at the tracking's 1 ms)
            best, note = choose_orientation(raw, s_a, s_b, rv, search=search, coarse_step=0.005)
            res = estimate_offset(raw.oriented(best.orientation), s_a, s_b, rv, search=search, coarse_step=0.001)
            res = replace(res, orientation=best.orientation)
            if res.confidence < self.opts.min_confidence:
                raise InputError(None, f"confidence {res.confidence:.2f} < min_confidence {self.opts.min_confidence:g}")
        except InputError as err:
            self.undecided += 1
            if self.undecided == 1:
                log.warning(
                    f"sync: orientation=auto: {err.problem}; the output stays "
                    f"unstabilized and the search is retried every {self.opts.every_s:g} s"
                )
            return
        if self._accept(res, s_a, s_b):
            self.orientation_note = note
            self.orientation = res.orientation  # (after the offset: the live loop reads it first)
            log.info(f"sync: {note}")

    def _accept(self, res, s_a: np.ndarray, s_b: np.ndarray) -> bool:
        first = not self.estimates
        if res.confidence < self.opts.min_confidence:
            self.rejected += 1
            if first and self.rejected == 1:
                log.warning(
                    f"sync: the start-up estimate is not trusted (confidence {res.confidence:.2f} < min_confidence "
                    f"{self.opts.min_confidence:g}, {res.n_pairs} frame pairs): the offset stays "
                    f"{self.used * 1e3:.1f} ms and is retried every {self.opts.every_s:g} s; a wrong orientation=, "
                    "or too little rotation in the video?"
                )
            return False
        self.estimates.append((0.5 * (float(s_a.min()) + float(s_b.max())), res.offset, res.confidence))
        self.target = res.offset
        if first:
            self.used = res.offset
            log.info(
                f"sync: IMU offset {res.offset * 1e3:.1f} ms (confidence {res.confidence:.2f}, {res.n_pairs} frame "
                f"pairs); tracked every {self.opts.every_s:g} s"
            )
        return True

    def stop(self) -> None:
        self.stopping.set()

"""IMU gaps in the live loop bridged from the optical flow.

A frame the IMU does not cover (after ``imu_wait_s``; or inside a step between samples over ``bridge_gap_s``,
which the integrator would bridge by a straight rate interpolation) gets its real camera from the previous
frame's composed with the flow rotation between the two: DIS flow on their gray images at ``width`` px
(:class:`~fwstab.motion.flow.dis.DISFlow`), the rotation fitted to it
(:func:`~fwstab.motion.rotation.rotation_from_flow`) over the textured samples only. The rotation is taken as
a constant rate between the two frames' weighted mean read-out times and continued from the track's end
(:meth:`fwstab.live.track.LiveTrack.bridge`), so the frame's rows are spread over its readout as the
integrator spreads a gyro's. The gray images are made only while bridging (the frame before the gap's from
its decoded frame, kept). When the samples come back, the gyro's integral goes on from the bridged
orientation (no jump).

A pair whose flow has fewer than ``min_points`` textured samples, a non-finite fit or under ``min_inliers`` of
inliers, and a gap longer than ``max_s``, fall back to holding the last orientation (counted as held). Each
gap is reported once it ends, naming its frames (:class:`GapLog`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import cv2
import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel
from fwstab.io.video import luma_of
from fwstab.live.track import LiveTrack
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.prepare import working_camera
from fwstab.motion.rotation import rotation_from_flow

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BridgeOptions:
    """See ``conf/live.yaml``'s ``bridge`` for each key."""

    gap_s: float = 0.02  # s: a step between samples beyond which the flow bridges it
    width: int = 320  # px, the flow's working width
    min_points: int = 60  # textured flow samples a pair needs
    min_inliers: float = 0.5  # share of the fit's samples within 3 robust scales
    max_s: float = 2.0  # s: a gap bridged for longer is held from there
    texture: float = 2.0  # gray levels per px: a sample's gradient for it to count as textured
    mask_flat: bool = True  # the flat samples (of the first frame) left out of the fit
    step: int = 4  # px between flow samples
    preset: str = "ultrafast"  # DIS
    finest_scale: int = 1  # DIS's finest pyramid level (the preset's 2 underestimates the rotation by 3-7 %)
    lk: int = 0  # window (px) of a Lucas-Kanade refinement of the textured samples' flow (0: none)

    def __post_init__(self) -> None:
        if float(self.gap_s) <= 0 or float(self.max_s) < 0 or int(self.width) < 32 or int(self.step) < 1:
            raise InputError(None, "bridge: gap_s must be > 0, max_s >= 0, width >= 32 px, step >= 1")
        if self.preset not in ("ultrafast", "fast", "medium") or int(self.finest_scale) < 0 or int(self.lk) < 0:
            raise InputError(None, "bridge: preset must be ultrafast, fast or medium; finest_scale and lk >= 0")


class FlowBridge:
    """Per frame (:meth:`frame`): bridge ``track`` up to the frame's last row when the IMU does not cover it."""

    def __init__(self, camera: CameraModel, readout: float, opts: BridgeOptions | None = None) -> None:
        self.opts = opts or BridgeOptions()
        self.cam = working_camera(camera, self.opts.width)
        self.readout, self.height = float(readout), int(camera.height)
        self.flow = DISFlow(preset=self.opts.preset, finest_scale=self.opts.finest_scale)
        self._gray: tuple[int, np.ndarray, np.ndarray] | None = None  # the last frame: (index, gray, flat)
        self.frames = 0  # frames bridged
        self.failed = 0  # frames the flow could not bridge (held)
        self.cpu_s = 0.0  # CPU seconds in the bridge (gray images, flow, fit)
        self.wall_s = 0.0  # ... and wall-clock seconds
        self.log = GapLog()

    def _small(self, fr) -> tuple[np.ndarray, np.ndarray]:
        """A frame's gray image at the working size and where it is flat (too little gradient to follow)."""
        if self._gray is not None and self._gray[0] == fr.index:
            return self._gray[1], self._gray[2]
        g = luma_of(fr.frame, (self.cam.width, self.cam.height), lut_first=False)
        grad = np.abs(cv2.Sobel(g, cv2.CV_16S, 1, 0, ksize=3)) + np.abs(cv2.Sobel(g, cv2.CV_16S, 0, 1, ksize=3))
        return g, grad < 8.0 * self.opts.texture  # (the 3x3 Sobel's gain: 4 per direction)

    def rotation(self, prev, fr) -> tuple[float, float, np.ndarray] | None:
        """``(s_a, s_b, rotvec)``: the body-frame rotation from ``prev`` to ``fr`` (decoded frames with ``t``
        and ``index``) between its read-out times (video clock), None when the flow cannot tell."""
        (a, flat_a), (b, flat_b) = self._small(prev), self._small(fr)
        self._gray = (fr.index, b, flat_b)
        st = self.opts.step
        if min((~f[2:-2:st, 2:-2:st]).sum() for f in (flat_a, flat_b)) < self.opts.min_points:
            return None  # nothing in a frame to follow
        flat = flat_a if self.opts.mask_flat else None
        flow = self.flow.compute(a, b)
        if self.opts.lk:
            flow = self._refined(a, b, flow, flat_a)
        r = rotation_from_flow(self.cam, flow, mask=flat, step=self.opts.step)
        if r.n < self.opts.min_points or not np.isfinite(r.rotvec).all() or r.inliers < self.opts.min_inliers:
            return None
        h = self.cam.height
        return prev.t + r.row_a / h * self.readout, fr.t + r.row_b / h * self.readout, r.rotvec

    def _refined(self, a: np.ndarray, b: np.ndarray, flow: np.ndarray, flat: np.ndarray) -> np.ndarray:
        H, W = a.shape
        st = self.opts.step
        ys, xs = np.mgrid[2 : H - 2 : st, 2 : W - 2 : st]
        ok = ~flat[ys, xs]
        ys, xs = ys[ok], xs[ok]
        p0 = np.stack([xs, ys], -1).astype(np.float32)
        p1 = p0 + np.stack([flow[0, ys, xs], flow[1, ys, xs]], -1)
        w = int(self.opts.lk)
        p1, status, _ = cv2.calcOpticalFlowPyrLK(
            a,
            b,
            p0[:, None],
            p1[:, None].copy(),
            winSize=(w, w),
            maxLevel=1,
            flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
            criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 10, 0.01),
        )
        good = status[:, 0] == 1
        out = flow.copy()
        d = p1[:, 0] - p0
        out[0, ys[good], xs[good]] = d[good, 0]
        out[1, ys[good], xs[good]] = d[good, 1]
        return out

    def frame(self, track: LiveTrack, prev, fr, offset: float, need: float) -> bool:
        """Bridge ``track`` (IMU clock) to ``need`` for the frame ``fr`` after ``prev`` (None: the first) when it
        does not reach it; True when bridged. A frame it cannot bridge is left to be held."""
        if track.last >= need - 1e-9:
            self.log.covered(fr.index)
            return False
        ok = False
        c0, w0 = time.thread_time(), time.perf_counter()
        if prev is not None and len(track.t) >= 2 and need - track.t_real <= self.opts.max_s:
            try:
                got = self.rotation(prev, fr)
            except (cv2.error, ValueError) as err:  # a frame the flow cannot take: held, never a crash
                log.debug(f"frame {fr.index}: no flow rotation ({err})")
                got = None
            if got is not None:
                s_a, s_b, rv = got
                track.bridge(s_a - offset, s_b - offset, rv, need)
                ok = True
        if not ok:
            track.settle(need)
        self.cpu_s += time.thread_time() - c0
        self.wall_s += time.perf_counter() - w0
        if not ok and track.last >= need - 1e-9:  # past the gap's end: the rate interpolation reaches it
            self.log.covered(fr.index)
            return False
        self.frames += ok
        self.failed += not ok
        self.log.gap(fr.index, fr.t, ok)
        return ok

    def finish(self) -> None:
        self.log.covered(None)


class GapLog:
    """The frames of each gap, bridged or held, warned about once the gap ends (or the run does)."""

    def __init__(self) -> None:
        self.first: tuple[int, float] | None = None
        self.last: int = -1
        self.bridged = self.held = 0
        self.gaps = 0

    def gap(self, index: int, t: float, bridged: bool) -> None:
        if self.first is None:
            self.first = (index, t)
        self.last = index
        self.bridged += bridged
        self.held += not bridged

    def covered(self, index: int | None) -> None:
        if self.first is None:
            return
        (i0, t0), i1 = self.first, self.last
        self.gaps += 1
        how = f"{self.bridged} bridged from the optical flow" + (
            f", {self.held} held (the flow could not bridge them)" if self.held else ""
        )
        log.warning(f"IMU gap at frames {i0}-{i1} (from {t0:.3f} s): {how}")
        self.first, self.bridged, self.held = None, 0, 0

"""The adaptive zoom fed frame chunks (the streaming path of :mod:`fwstab.stabilize.stream`, a live mode's).

:class:`~fwstab.warp.zoom.AdaptiveZoom` is per frame the requirement (local: that frame's virtual camera and
real rows), then a running max over ``±W`` frames and a ``2W + 1``-tap Hann mean of it
(:func:`~fwstab.warp.zoom.smooth_zoom`): frame ``k``'s zoom depends on the requirements of frames
``k - 2W .. k + 2W`` only. :class:`ZoomStream` keeps those, returns a frame's zoom once frame ``k + 2W`` has
been pushed (``lookahead = 2W``) and computes it from the same window: the zooms equal
:meth:`AdaptiveZoom.solve`'s on the whole path bit for bit (tested for any chunking).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fwstab.geometry.camera import CameraModel
from fwstab.warp.core import OutputLens
from fwstab.warp.zoom import AdaptiveZoom, required_zoom, smooth_zoom, smoothing_window


class ZoomStream:
    """``push(q_virtual (n, 4), q_rows (n, R, 4))`` -> the zooms ``(m,)`` of the frames now final, in order;
    :meth:`finish` the rest. ``infeasible`` lists the frames (indices from the first pushed) that need more
    than ``policy.max_zoom`` (their crop shows borders)."""

    def __init__(
        self,
        policy: AdaptiveZoom,
        camera: CameraModel,
        width: int,
        height: int,
        fps: float,
        lens: OutputLens | None = None,
    ) -> None:
        if policy.smoothing_s > 0 and not float(fps) > 0:
            raise ValueError("adaptive zoom: fps is required when smoothing_s > 0")
        self.policy, self.camera, self.size, self.fps, self.lens = policy, camera, (width, height), float(fps), lens
        self.W = smoothing_window(self.fps, policy.smoothing_s)
        self.lookahead = 2 * self.W
        self._req = np.empty(0)  # the requirements of frames [self._base, pushed)
        self._base = 0
        self._next = 0  # the first frame not returned
        self.infeasible: list[int] = []

    @property
    def pushed(self) -> int:
        return self._base + len(self._req)

    def push(self, q_virtual: Any, q_rows: Any) -> np.ndarray:
        if not len(q_virtual):
            return np.empty(0)
        p = self.policy
        req, bad = required_zoom(
            self.camera,
            q_virtual,
            q_rows,
            width=self.size[0],
            height=self.size[1],
            min_zoom=p.min_zoom,
            max_zoom=p.max_zoom,
            samples_per_side=p.samples_per_side,
            margin_px=p.margin_px,
            tol=p.tol,
            iterations=p.iterations,
            lens=self.lens,
        )
        self.infeasible += [self.pushed + int(i) for i in np.flatnonzero(bad)]
        self._req = np.concatenate([self._req, np.asarray(req, dtype=np.float64)])
        return self._emit(self.pushed - self.lookahead)

    def finish(self) -> np.ndarray:
        return self._emit(self.pushed)

    def _emit(self, stop: int) -> np.ndarray:
        """The zooms of frames ``[next, stop)`` from the kept window: it starts ``2W`` before ``next`` (or at the
        first frame, where :func:`smooth_zoom` pads as on the whole path) and ends at the last frame pushed,
        which is ``2W`` after ``stop`` or the path's end (padded there as on the whole path)."""
        if stop <= self._next:
            return np.empty(0)
        z = smooth_zoom(self._req, self.fps, self.policy.smoothing_s)  # window [base, pushed)
        out = z[self._next - self._base : stop - self._base]
        self._next = stop
        keep = max(0, self._next - self.lookahead - self._base)
        self._req, self._base = self._req[keep:], self._base + keep
        return out

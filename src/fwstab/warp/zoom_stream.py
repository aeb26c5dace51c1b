"""The adaptive zoom fed frame chunks (the streaming path of :mod:`fwstab.stabilize.stream`, a live mode's).

:class:`~fwstab.warp.zoom.AdaptiveZoom` is per frame the requirement (local: that frame's virtual camera and
real rows), then a running max over ``±W`` frames and a ``2W + 1``-tap Hann mean of it
(:func:`~fwstab.warp.zoom.smooth_zoom`): frame ``k``'s zoom depends on the requirements of frames
``k - 2W .. k + 2W`` only. :class:`ZoomStream` returns a frame's zoom once frame ``k + 4W`` has been pushed
(``lookahead = 4W``: ``2W`` for those requirements, ``2W`` more so that they may stop early, below), computed
from that window: the zooms equal :meth:`AdaptiveZoom.solve`'s on the whole path bit for bit (tested for any
chunking).

The requirement is bisected lazily, as the whole-clip zoom does (:func:`~fwstab.warp.zoom.required_zoom`'s
``decisive_window``): a pushed frame is only tested at the zoom bounds; when frames are due, the frames that
influence them (``±2W``) are bisected step by step together (later frames take a few steps along, so that
their brackets' lower ends certify), and after each step a frame that can no longer be the maximum of any
window holding it stops (its bracket's upper end stands in for it). Only frames whose
windows lie wholly among the frames already pushed may stop (a window reaching past the last frame pushed is
not known yet; at :meth:`finish` the path's end pads as on the whole path), so every stop holds for good and
the window maxima, hence the zooms, are those of the exact requirements.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from fwstab.geometry.camera import CameraModel
from fwstab.geometry.quaternion import quat_normalize
from fwstab.warp.core import OutputLens
from fwstab.warp.zoom import (
    AdaptiveZoom,
    FixedZoom,
    bisect_step,
    border_points,
    crop_inside,
    lens_valid,
    smooth_zoom,
    smoothing_window,
    undecisive,
)

#: steps a frame not yet needed takes ahead (its bracket's lower end then certifies its neighbours)
PRESTEPS = 4


class FixedZoomStream:
    """:class:`~fwstab.warp.zoom.FixedZoom` fed frame chunks: every frame's zoom at once (no look-ahead; never
    infeasible, as the whole-clip fixed zoom)."""

    def __init__(self, policy: FixedZoom) -> None:
        self.zoom, self.lookahead, self.infeasible = float(policy.zoom), 0, []

    def push(self, q_virtual: Any, q_rows: Any) -> np.ndarray:
        return np.full(len(q_virtual), self.zoom)

    def finish(self) -> np.ndarray:
        return np.empty(0)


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
        self.lookahead = 4 * self.W  # 2W for the window maxima, 2W more so the frames they need may stop early
        span = max(policy.max_zoom - policy.min_zoom, 0.0)
        self._steps = max(1, math.ceil(math.log2(max(span / policy.tol, 1.0)))) if span > 0 else 0
        self._points = border_points(width, height, policy.samples_per_side)
        self._valid = lens_valid(camera)
        # per frame of [base, pushed): the cameras, the bracket, settled (a final value), active (bisecting)
        self._qv = torch.empty((0, 4), dtype=torch.float64)
        self._qr: torch.Tensor | None = None
        self._lo = torch.empty(0, dtype=torch.float64)
        self._hi = torch.empty(0, dtype=torch.float64)
        self._value = torch.empty(0, dtype=torch.float64)
        self._settled = torch.empty(0, dtype=torch.bool)
        self._active = torch.empty(0, dtype=torch.bool)
        self._done = torch.empty(0, dtype=torch.int64)  # bisection steps taken
        self._base = 0
        self._next = 0  # the first frame not returned
        self.infeasible: list[int] = []

    @property
    def pushed(self) -> int:
        return self._base + len(self._lo)

    def _feasible(self, z: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        """Feasibility of zoom ``z`` for the buffered frames ``idx`` (as :func:`required_zoom`'s)."""
        if not idx.numel():
            return torch.zeros(0, dtype=torch.bool)
        p = self.policy
        return crop_inside(
            self.camera,
            z,
            self._qv[idx],
            self._qr[idx],  # type: ignore[index]
            width=self.size[0],
            height=self.size[1],
            points=self._points,
            margin_px=p.margin_px,
            iterations=p.iterations,
            valid=self._valid,
            lens=self.lens,
        )

    def push(self, q_virtual: Any, q_rows: Any) -> np.ndarray:
        if not len(q_virtual):
            return np.empty(0)
        qv = quat_normalize(torch.as_tensor(np.asarray(q_virtual), dtype=torch.float64))
        qr = quat_normalize(torch.as_tensor(np.asarray(q_rows), dtype=torch.float64))
        n, p = qv.shape[0], self.policy
        new = torch.arange(len(self._lo), len(self._lo) + n)
        self._qv = torch.cat([self._qv, qv])
        self._qr = qr if self._qr is None else torch.cat([self._qr, qr])
        lo = torch.full((n,), float(p.min_zoom), dtype=torch.float64)
        hi = torch.full((n,), float(p.max_zoom), dtype=torch.float64)
        ok_lo, bad = self._feasible(lo, new), ~self._feasible(hi, new)
        settled = ok_lo | bad
        self.infeasible += [self.pushed + int(i) for i in torch.nonzero(bad).flatten()]
        self._lo, self._hi = torch.cat([self._lo, lo]), torch.cat([self._hi, hi])
        self._value = torch.cat([self._value, torch.where(ok_lo & ~bad, lo, hi)])
        self._settled = torch.cat([self._settled, settled])
        self._active = torch.cat([self._active, ~settled if self._steps else torch.zeros(n, dtype=torch.bool)])
        self._done = torch.cat([self._done, torch.zeros(n, dtype=torch.int64)])
        return self._emit(self.pushed - self.lookahead, final=False)

    def finish(self) -> np.ndarray:
        return self._emit(self.pushed, final=True)

    def _bisect(self, b: int, final: bool) -> None:
        """Bisect until every frame of buffer slots ``[0, b)`` is resolved: done (all steps: its bracket's upper
        end is the requirement) or stopped (no window it is in can have it as its maximum). The frames after
        ``b`` take at most :data:`PRESTEPS` steps meanwhile (their lower ends certify the others)."""
        W, n = self.W, len(self._lo)
        slots = torch.arange(n)
        may_stop = torch.ones(n, dtype=torch.bool) if final else slots + 2 * W < n  # windows wholly pushed
        if self._base > 0:
            may_stop &= slots >= 2 * W  # (windows reaching before the buffer: already final frames only)
        needed = slots < b
        while True:
            live = self._active & (self._done < self._steps)
            if not bool((live & needed).any()):
                break
            idx = torch.nonzero(live & (needed | (self._done < PRESTEPS))).flatten()
            bisect_step(self._lo, self._hi, idx, self._feasible)
            self._done[idx] += 1
            if W > 0:
                self._active &= ~(undecisive(self._settled, self._value, self._lo, self._hi, W) & may_stop)
        self._active &= self._done < self._steps

    def _emit(self, stop: int, final: bool) -> np.ndarray:
        """The zooms of frames ``[next, stop)`` (all of them when ``final``)."""
        if stop <= self._next:
            return np.empty(0)
        self._bisect(min(stop + 2 * self.W - self._base, len(self._lo)), final)
        req = torch.where(self._settled, self._value, self._hi).numpy()
        z = smooth_zoom(req, self.fps, self.policy.smoothing_s)  # the kept window [base, pushed)
        out = z[self._next - self._base : stop - self._base]
        self._next = stop
        keep = max(0, self._next - 2 * self.W - self._base)  # the frames the next zooms' windows reach back to
        if keep:
            self._base += keep
            for name in ("_qv", "_qr", "_lo", "_hi", "_value", "_settled", "_active", "_done"):
                setattr(self, name, getattr(self, name)[keep:])
        return out

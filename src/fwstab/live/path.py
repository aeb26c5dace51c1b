"""Live virtual cameras with a look-ahead of ``L`` frames, and the crop budget that keeps them inside the source.

Live there is no whole-clip zoom pass: the output has one fixed zoom, and the path must stay where that crop
fits. Two paths (:func:`live_path`), each fed frame by frame (``push(t, q_mid, q_rows)``) and returning the
virtual cameras of the frames now final, frame ``k`` once frame ``k + L`` has been pushed:

- ``plain``: the method's own :class:`~fwstab.smoothing.base.PathStream` (``method=causal``: the fixed-lag
  slerp low-pass), unchanged: replayed, it gives exactly the offline streamed plan (``stream_path=true``) at
  the same fixed zoom. Frames whose crop would leave the source are only counted.
- ``adaptive``: the same fixed-lag filter with a **speed-adaptive time constant** ``τ_k = τ / (1 + |ω̄_k| /
  speed_ref)`` (``ω̄``: the real camera's world-frame angular velocity, low-passed over ``speed_tau``; a
  vector mean, so jitter averages out and a pan does not), so intentional turns are followed with less lag;
  and a **crop-aware pull toward the real camera**: the forward state is pulled so that its crop keeps
  ``pull`` of the budget (feedback: the filter itself stays near the fitting region), and every output is
  pulled the least amount that makes it fit (a slerp toward the frame's real mid-row camera).

:class:`CropBudget` makes "fits" cheap enough per frame: the crop's border points are mapped to the source for
a still camera at the zoom and linearised in the correction's rotation vector ``e`` (one-sided secants per
axis, taken at the axis' own limit), giving linear constraints ``a·e <= b`` (source bounds left, right, top,
bottom of every border point). Along the slerp toward the real camera, ``e(λ) = λ e`` exactly, so the largest
fitting share ``λ`` is a closed-form minimum over the constraints. Rolling shutter: a point landing on row
``y`` sees the real camera of that row, so its ``e`` is shifted by that row's rotation from the mid row.
``safety`` keeps a share of each slack for what the linearisation misses (tested against the exact
:func:`fwstab.warp.zoom.crop_inside` on random corrections).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from fwstab.geometry.camera import CameraModel
from fwstab.geometry.rotations import SignCarry, qconj, qexp, qlog, qmul
from fwstab.smoothing.base import PathStream, slerp_pass
from fwstab.warp.core import OutputLens, output_K, output_to_source
from fwstab.warp.zoom import border_points

_ID = np.array([1.0, 0.0, 0.0, 0.0])


class CropBudget:
    """Linear constraints on the correction ``e`` (rad, camera frame, real -> virtual) for a crop at ``zoom``
    (module docstring); :meth:`share` is the largest fitting share of a correction."""

    def __init__(
        self,
        camera: CameraModel,
        zoom: float,
        width: int,
        height: int,
        rows: np.ndarray,
        lens: OutputLens | None = None,
        samples_per_side: int = 16,
        margin_px: float = 0.0,
        safety: float = 0.9,
    ) -> None:
        self.zoom, self.safety = float(zoom), float(safety)
        self._camera, self._lens = camera, lens
        self._pts = border_points(width, height, samples_per_side)
        self._K = output_K(camera, np.array([self.zoom]), width, height)
        m = float(margin_px)
        self._bounds = (m, camera.width - 1.0 - m, m, camera.height - 1.0 - m)
        s0 = self._source(np.zeros((1, 3)))[0]  # (S, 2)
        self.b = self._slack(s0).reshape(-1)  # (S * 4,) slack of each bound; >= 0 when a still camera fits
        # first local slopes, then one-sided secants at each axis' own limit (the nonlinearity across the range)
        eye = np.eye(3)
        d = 1e-3
        loc = (self._slack(self._source(d * eye)) - self._slack(self._source(-d * eye))) / (2 * d)  # (3, S, 4)
        loc = loc.reshape(3, -1)
        lim = np.empty((2, 3))
        for j, sign in enumerate((1.0, -1.0)):
            g = sign * loc
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(g < -1e-9, self.b / -g, np.inf)
            lim[j] = np.clip(r.min(axis=1), 1e-3, 0.5)
        self.limits = lim  # rad, (+, -) per axis: the still camera's rotation limits (about)
        plus = (self._slack(self._source(lim[0][:, None] * eye)).reshape(3, -1) - self.b) / lim[0][:, None]
        minus = (self.b - self._slack(self._source(-lim[1][:, None] * eye)).reshape(3, -1)) / lim[1][:, None]
        self.a_plus, self.a_minus, self.a_mid = -plus.T, -minus.T, -loc.T  # (C, 3): a·e <= b
        # the row each border point lands on (still camera), to shift its e by that row's rolling shutter
        y = np.clip(s0[:, 1], 0.0, camera.height - 1.0)
        r = np.asarray(rows, dtype=np.float64)
        k = np.clip(np.searchsorted(r, y) - 1, 0, max(len(r) - 2, 0))
        w = np.where(len(r) > 1, (y - r[k]) / np.maximum(r[np.minimum(k + 1, len(r) - 1)] - r[k], 1e-9), 0.0)
        self._rk, self._rw = np.repeat(k, 4), np.repeat(np.clip(w, 0.0, 1.0), 4)
        self.fits_still = bool((self.b >= 0).all())

    def _source(self, e: np.ndarray) -> np.ndarray:
        """Source points ``(B, S, 2)`` of the border for corrections ``e (B, 3)`` (a still camera)."""
        qv = qexp(np.asarray(e, dtype=np.float64))
        qr = np.tile(_ID, (qv.shape[0], 2, 1))
        return output_to_source(self._pts, self._K, qv, qr, self._camera, 3, extrapolate_rows=True, lens=self._lens)

    def _slack(self, s: np.ndarray) -> np.ndarray:
        x0, x1, y0, y1 = self._bounds
        return np.stack([s[..., 0] - x0, x1 - s[..., 0], s[..., 1] - y0, y1 - s[..., 1]], axis=-1)

    def usage(self, q_mid: np.ndarray, q_virtual: np.ndarray, q_rows: np.ndarray) -> float:
        """The share of the budget the correction ``e = log(q_mid^-1 q_virtual)`` uses: ``1 / λ`` for the largest
        fitting share ``λ`` of it (<= 1: it fits; ``inf`` when even the real camera does not; the rows ``q_rows
        (R, 4)``: the frame's real cameras)."""
        e = qlog(qmul(qconj(q_mid), q_virtual))
        d = qlog(qmul(qconj(q_mid)[None], q_rows))  # (R, 3): each row's rotation from the mid row
        k1 = np.minimum(self._rk + 1, len(d) - 1)
        dp = d[self._rk] * (1.0 - self._rw)[:, None] + d[k1] * self._rw[:, None]  # (C, 3)
        rhs = self.safety * self.b + np.einsum("cj,cj->c", self.a_mid, dp)
        if (rhs <= 0).any():
            return float("inf")
        a = np.where(e > 0, self.a_plus, self.a_minus) @ e
        return float(max(0.0, (a / rhs).max()))

    def share(self, q_mid: np.ndarray, q_virtual: np.ndarray, q_rows: np.ndarray, keep: float = 1.0) -> float:
        """The largest ``λ`` in ``[0, 1]`` such that ``q_mid ⊗ exp(λ e)`` fits with ``keep`` of the budget used
        (:meth:`usage`); 0 when even the real camera does not fit."""
        u = self.usage(q_mid, q_virtual, q_rows)
        return 1.0 if u <= keep else float(keep / u)


def _toward(q_real: np.ndarray, q_virtual: np.ndarray, share: float) -> np.ndarray:
    """``q_real ⊗ exp(share · log(q_real^-1 q_virtual))``: the slerp from the real camera."""
    if share >= 1.0:
        return q_virtual
    return qmul(q_real, qexp(share * qlog(qmul(qconj(q_real), q_virtual))))


@dataclass
class PathCounts:
    """What a live path did: frames emitted, pulled toward the real camera (its filter state or its output), whose
    crop does not fit even at the real camera (borders show; for the plain path: every frame that does not fit)."""

    frames: int = 0
    pulled: int = 0
    outside: int = 0


class LivePath(ABC):
    lookahead: int = 0
    counts: PathCounts

    def see(self, frame: Any, t_start: float, track: Any, offset: float) -> None:
        """The next frame's image and start time, the live track and the offset in use, before its :meth:`push`
        (a path that reads the video: :class:`~fwstab.live.model.ModelPath`; the classical ones ignore it)."""
        return None

    @abstractmethod
    def push(self, t: float, q: np.ndarray, q_rows: np.ndarray) -> list[np.ndarray]:
        """Virtual cameras of the frames now final (in order)."""

    @abstractmethod
    def finish(self) -> list[np.ndarray]:
        """Virtual cameras of the frames left."""


class PlainPath(LivePath):
    """A method's :class:`PathStream`, frame by frame; with a budget, frames that do not fit are counted."""

    def __init__(self, stream: PathStream, budget: CropBudget | None = None) -> None:
        self.stream, self.budget, self.lookahead = stream, budget, int(stream.lookahead)
        self.counts = PathCounts()
        self._wait: list[tuple[np.ndarray, np.ndarray]] = []

    def _out(self, v: np.ndarray) -> list[np.ndarray]:
        out = []
        for row in v:
            q, rows = self._wait.pop(0)
            if self.budget is not None and self.budget.share(q, row, rows) < 1.0:
                self.counts.outside += 1
            self.counts.frames += 1
            out.append(row)
        return out

    def push(self, t: float, q: np.ndarray, q_rows: np.ndarray) -> list[np.ndarray]:
        self._wait.append((np.asarray(q, float), np.asarray(q_rows, float)))
        return self._out(self.stream.push(np.array([t]), np.asarray(q, float)[None]))

    def finish(self) -> list[np.ndarray]:
        return self._out(self.stream.finish())


class AdaptivePath(LivePath):
    """The fixed-lag slerp low-pass with a speed-adaptive time constant and the crop-aware pull (module
    docstring); ``budget=None``: no pull."""

    def __init__(
        self,
        time_constant: float = 0.25,
        lookahead: int = 3,
        speed_ref: float = 3.0,
        speed_tau: float = 0.5,
        budget: CropBudget | None = None,
        pull: float = 1.0,
    ) -> None:
        if int(lookahead) < 0:
            raise ValueError(f"lookahead must be >= 0 frames, got {lookahead}")
        self.tau, self.lookahead = float(time_constant), int(lookahead)
        self.speed_ref, self.speed_tau, self.budget, self.pull = float(speed_ref), float(speed_tau), budget, float(pull)
        self.counts = PathCounts()
        self._win: list[tuple] = []  # per frame: t, q, rows, forward state, tau, whether the state was pulled
        self._s: np.ndarray | None = None
        self._w = np.zeros(3)
        self._prev: tuple[float, np.ndarray] | None = None
        self._signs = SignCarry()

    def _alpha(self, dt: float, tau: float) -> float:
        return 1.0 if tau <= 0 else float(-np.expm1(-dt / tau))

    def push(self, t: float, q: np.ndarray, q_rows: np.ndarray) -> list[np.ndarray]:
        q, rows, t = np.asarray(q, float), np.asarray(q_rows, float), float(t)
        tau = self.tau
        if self._prev is None:
            s = q
        else:
            t0, q0 = self._prev
            if not t > t0:
                raise ValueError("frame times must be strictly increasing")
            q = q if float(q @ q0) >= 0 else -q
            dt = t - t0
            w = qlog(qmul(q, qconj(q0))) / dt  # world-frame angular velocity
            self._w = self._w + self._alpha(dt, self.speed_tau) * (w - self._w)
            tau = self.tau / (1.0 + float(np.linalg.norm(self._w)) / self.speed_ref) if self.speed_ref > 0 else self.tau
            s = slerp_pass(np.stack([self._s, q]), np.array([0.0, self._alpha(dt, tau)]))[1]
        share = 1.0
        if self.budget is not None:
            share = self.budget.share(q, s, rows, keep=self.pull)
            s = _toward(q, s, share)
        self._s, self._prev = s, (t, q)
        self._win.append((t, q, rows, s, tau, share < 1.0))
        return [self._emit(len(self._win) - 1)] if len(self._win) > self.lookahead else []

    def _emit(self, last: int) -> np.ndarray:
        """The output of the window's first frame, the backward pass starting at window frame ``last``."""
        win = self._win
        s = win[last][3]
        for i in range(last - 1, -1, -1):
            a = self._alpha(win[i + 1][0] - win[i][0], win[i][4])
            s = slerp_pass(np.stack([s, win[i][3]]), np.array([0.0, a]))[1]
        _, q, rows, _, _, pulled = win.pop(0)
        self.counts.frames += 1
        if self.budget is not None:
            share = self.budget.share(q, s, rows)
            pulled |= share < 1.0
            self.counts.outside += share <= 0.0
            s = _toward(q, s, share)
        self.counts.pulled += pulled
        return self._signs(s[None])[0]

    def finish(self) -> list[np.ndarray]:
        out = []
        while self._win:
            out.append(self._emit(len(self._win) - 1))
        return out

"""Keeping a live path's crop inside the source without passing the real camera's shake: :class:`CropKeeper`.

Pulling each output the least amount that fits toward the *real* camera (the clamp ``r ⊗ exp(λ e)``) passes the
share ``1 - λ`` of the real camera's shake straight through whenever the path touches the crop's boundary. The
keeper pulls toward a smooth camera that fits instead, by a share that changes smoothly:

- the **anchor** ``s_k``: a short-time-constant crop-aware live path of the real camera (an
  :class:`~fwstab.live.path.AdaptivePath` with ``anchor_tau`` and the same look-ahead ``L``, its own state
  feedback and output pull), so it stays near the real camera, inside the crop, and much smoother than it;
- the output ``o_k = slerp(v_k, s_k, μ_k)`` (``v_k``: the path's own camera, the network's or the smoother's).
  ``need_k`` is the least share at which ``o_k`` uses at most ``keep`` of the crop budget
  (:meth:`~fwstab.live.path.CropBudget.usage`, bisection); the same is asked of frames ``k + 1 .. k + L``, whose
  real cameras have arrived (``v``, ``s`` carried on at their last angular velocity), ramped down linearly over
  the look-ahead, so the pull starts before the boundary. ``μ_k`` takes the largest of those at once and
  otherwise decays with the time constant ``release`` (a slow, smooth release).
- a last guard: whatever still does not fit (the linearised budget, ``keep = 1``) is pulled toward the real
  camera as the clamp does; frames that do not fit even there are counted ``outside``.

A path that never uses more than ``keep`` of the budget (nor will in its look-ahead) is returned unchanged (the
same array). Latency: nothing beyond the path's ``L`` frames (the anchor has the same look-ahead). Cost per
frame: the anchor's filter step and a few budget evaluations (``L + 1`` bisections of 12 steps, only for the
frames near the boundary).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fwstab.geometry.rotations import SignCarry, qconj, qexp, qlog, qmul
from fwstab.live.path import AdaptivePath, CropBudget, LivePath, PathCounts, _toward


def _slerp(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    if u <= 0.0:
        return a
    b = b if float(a @ b) >= 0 else -b
    return qmul(a, qexp(u * qlog(qmul(qconj(a), b))))


class CropKeeper:
    """The crop-keeping stage of a live path with look-ahead ``lookahead`` (module docstring): :meth:`push` each
    arriving real camera, :meth:`finish` at the end, and :meth:`keep` the path's camera of each frame in order."""

    def __init__(
        self,
        budget: CropBudget,
        lookahead: int,
        anchor_tau: float = 0.1,
        keep: float = 0.8,
        release: float = 0.3,
        speed_ref: float = 3.0,
        speed_tau: float = 0.5,
        anchor_pull: float = 1.0,
        steps: int = 12,
    ) -> None:
        if not 0.0 < float(keep) <= 1.0 or float(release) < 0 or float(anchor_tau) < 0:
            raise ValueError(f"keep must be in (0, 1], release and anchor_tau >= 0 (got {keep}, {release})")
        self.budget, self.lookahead, self.keep_share = budget, int(lookahead), float(keep)
        self.release, self.steps = float(release), int(steps)
        self.anchor = AdaptivePath(float(anchor_tau), self.lookahead, speed_ref, speed_tau, budget, anchor_pull)
        self.counts = PathCounts()
        self._frames: list[tuple[float, np.ndarray, np.ndarray]] = []  # t, q_mid, rows of frames not yet kept
        self._anchors: list[np.ndarray] = []
        self._mu, self._t = 0.0, None
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # the last frame's v and s

    @classmethod
    def of(cls, opts: Any, budget: CropBudget, lookahead: int) -> CropKeeper:
        """The keeper of the live options ``opts`` (:class:`~fwstab.live.run.LiveOptions`: ``anchor_tau``,
        ``keep_share``, ``release_s``; the anchor's ``speed_ref``, ``speed_tau``, ``pull``)."""
        o = opts
        return cls(budget, lookahead, o.anchor_tau, o.keep_share, o.release_s, o.speed_ref, o.speed_tau, o.pull)

    def push(self, t: float, q: np.ndarray, q_rows: np.ndarray) -> None:
        q, rows = np.asarray(q, float), np.asarray(q_rows, float)
        self._frames.append((float(t), q, rows))
        self._anchors += self.anchor.push(t, q, rows)

    def finish(self) -> None:
        self._anchors += self.anchor.finish()

    def _need(self, q: np.ndarray, rows: np.ndarray, v: np.ndarray, s: np.ndarray) -> float:
        """The least share toward ``s`` at which ``slerp(v, s, μ)`` uses at most ``keep`` of the budget."""
        usage, keep = self.budget.usage, self.keep_share
        if usage(q, v, rows) <= keep:
            return 0.0
        if usage(q, s, rows) > keep:
            return 1.0
        lo, hi = 0.0, 1.0
        for _ in range(self.steps):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if usage(q, _slerp(v, s, mid), rows) <= keep else (mid, hi)
        return hi

    def keep(self, v: np.ndarray) -> np.ndarray:
        """The output of the oldest frame not yet kept, the path's camera there ``v``."""
        t, q, rows = self._frames.pop(0)
        s = self._anchors.pop(0)
        v = np.asarray(v, float)
        need = self._need(q, rows, v, s)
        if self._last is not None:
            wv, ws = qmul(qconj(self._last[0]), v), qmul(qconj(self._last[1]), s)  # one frame's step of each
            wv, ws = (x if x[0] >= 0 else -x for x in (wv, ws))
            vj, sj = v, s
            for j, (_, qj, rj) in enumerate(self._frames[: self.lookahead], start=1):
                vj, sj = qmul(vj, wv), qmul(sj, ws)
                ramp = 1.0 - j / (self.lookahead + 1.0)
                if ramp * 1.0 > need:
                    need = max(need, ramp * self._need(qj, rj, vj, sj))
        mu = need
        if self._t is not None and self.release > 0:
            mu = max(need, self._mu * float(np.exp(-(t - self._t) / self.release)))
        mu = mu if mu >= 1e-4 else 0.0  # released: the path's own camera again
        self._mu, self._t, self._last = mu, t, (v, s)
        o = _slerp(v, s, mu)
        share = self.budget.share(q, o, rows)
        self.counts.frames += 1
        self.counts.pulled += mu > 0.0 or share < 1.0
        self.counts.outside += share <= 0.0
        return _toward(q, o, share)


class KeptPath(LivePath):
    """A live path whose outputs pass through a :class:`CropKeeper` of the same look-ahead (``see`` and
    ``reads_video`` forwarded to it)."""

    def __init__(self, inner: LivePath, keeper: CropKeeper) -> None:
        if keeper.lookahead != inner.lookahead:
            raise ValueError(f"the keeper's look-ahead {keeper.lookahead} is not the path's {inner.lookahead}")
        self.inner, self.keeper, self.lookahead = inner, keeper, inner.lookahead
        self.reads_video = bool(getattr(inner, "reads_video", False))
        self.counts = keeper.counts
        self._signs = SignCarry()

    def see(self, frame: Any, t_start: float, track: Any, offset: float) -> None:
        self.inner.see(frame, t_start, track, offset)

    def _out(self, vs: list[np.ndarray]) -> list[np.ndarray]:
        return [self._signs(self.keeper.keep(v)[None])[0] for v in vs]

    def push(self, t: float, q: np.ndarray, q_rows: np.ndarray) -> list[np.ndarray]:
        self.keeper.push(t, q, q_rows)
        return self._out(self.inner.push(t, q, q_rows))

    def finish(self) -> list[np.ndarray]:
        self.keeper.finish()
        return self._out(self.inner.finish())

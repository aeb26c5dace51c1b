"""Keeping a live path's crop inside the source without passing the real camera's shake: :class:`CropKeeper`.

Pulling each output the least amount that fits toward the *real* camera (the clamp ``r ⊗ exp(λ e)``) passes the
share ``1 - λ`` of the real camera's shake straight through whenever the path touches the crop's boundary. The
keeper pulls toward a smooth camera that fits instead, by a share that changes smoothly:

- the **anchor** ``s_k``: a crop-aware causal path of the real camera (an :class:`~fwstab.live.path.AdaptivePath`,
  time constant ``anchor_tau``, the same look-ahead ``L``, its own state feedback and output pull): inside the
  crop and much smoother than the real camera;
- the output ``o_k = r_k ⊗ exp(e_v + μ_k (e_s - e_v))`` (``e_v``, ``e_s``: the corrections from the real camera
  to the path's own camera ``v_k`` and to the anchor; to first order the slerp from ``v_k`` to ``s_k``, the
  real camera's shake cancelling). ``need_k``: the least ``μ`` at which the output uses at most ``keep`` of the
  crop budget, in closed form (:func:`least_share`: the linearised budget of
  :class:`~fwstab.live.path.CropBudget` is linear in ``μ`` between the points where a component of the
  correction changes sign). The same is asked of frames ``k + 1 .. k + L``, whose real cameras have arrived
  (``v``, ``s`` carried on at their last step), ramped down linearly over the look-ahead, so the pull starts
  before the boundary. ``μ_k`` takes the largest of those at once and otherwise falls back with the time
  constant ``release`` (below 1e-4: 0, the path's own camera again).
- a last guard: whatever still does not fit is pulled toward the real camera as the clamp does; frames that do
  not fit even there are counted ``outside``.

A path that never uses more than ``keep`` of the budget (nor will in its look-ahead) is returned unchanged (the
same array). Latency: nothing beyond the path's ``L`` frames (the anchor has the same look-ahead). Cost per
frame: the anchor's filter step (about 0.3 ms) and ``L + 1`` closed-form shares (about 0.7 ms at ``L = 3``,
whatever the frame size: the budget has a fixed number of border constraints).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from fwstab.geometry.rotations import SignCarry, qconj, qexp, qlog, qmul
from fwstab.live.path import AdaptivePath, CropBudget, LivePath, PathCounts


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
        self._frames: list[tuple[float, np.ndarray, np.ndarray]] = []  # t, q_mid, slack of frames not yet kept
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
        self._frames.append((float(t), q, self.budget.slack(q, rows)))
        self._anchors += self.anchor.push(t, q, rows)

    def finish(self) -> None:
        self._anchors += self.anchor.finish()

    def _need(self, q: np.ndarray, rhs: np.ndarray, v: np.ndarray, s: np.ndarray) -> float:
        """The least share ``μ`` toward ``s`` at which ``q ⊗ exp(e_v + μ (e_s - e_v))`` uses at most ``keep`` of
        the budget (``e``: the corrections of ``v`` and ``s``; the frame's slack ``rhs``)."""
        ev, es = _correction(q, v), _correction(q, s)
        return least_share(self.budget, ev, es - ev, rhs, self.keep_share)

    def keep(self, v: np.ndarray) -> np.ndarray:
        """The output of the oldest frame not yet kept, the path's camera there ``v``."""
        t, q, rhs = self._frames.pop(0)
        s = self._anchors.pop(0)
        v = np.asarray(v, float)
        need = self._need(q, rhs, v, s)
        if self._last is not None:
            wv, ws = qmul(qconj(self._last[0]), v), qmul(qconj(self._last[1]), s)  # one frame's step of each
            vj, sj = v, s
            for j, (_, qj, rj) in enumerate(self._frames[: self.lookahead], start=1):
                vj, sj = qmul(vj, wv), qmul(sj, ws)
                ramp = 1.0 - j / (self.lookahead + 1.0)
                if ramp > need:
                    need = max(need, ramp * self._need(qj, rj, vj, sj))
        mu = need
        if self._t is not None and self.release > 0:
            mu = max(need, self._mu * float(np.exp(-(t - self._t) / self.release)))
        mu = mu if mu >= 1e-4 else 0.0  # released: the path's own camera again
        self._mu, self._t, self._last = mu, t, (v, s)
        self.counts.frames += 1
        ev = _correction(q, v)
        e = ev + mu * (_correction(q, s) - ev) if mu > 0 else ev
        u = self.budget.usage_of(e, rhs)
        self.counts.pulled += mu > 0 or u > 1.0
        self.counts.outside += not np.isfinite(u)
        if mu == 0 and u <= 1.0:
            return v
        return qmul(q, qexp(e if u <= 1.0 else e / u))  # the last guard: toward the real camera


def _correction(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    d = qmul(qconj(q), v)
    return qlog(d if d[0] >= 0 else -d)


def least_share(budget: CropBudget, e: np.ndarray, d: np.ndarray, rhs: np.ndarray, keep: float) -> float:
    """The least ``μ`` in ``[0, 1]`` with ``budget.usage_of(e + μ d, rhs) <= keep`` (1 when none): in closed
    form, the budget being linear in ``e`` between the points where a component of ``e + μ d`` changes sign."""
    if (rhs <= 0).any():
        return 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        z = -e / d
    cuts = np.unique(np.r_[0.0, 1.0, z[np.isfinite(z) & (z > 0) & (z < 1)]])
    for m0, m1 in itertools.pairwise(cuts):
        a = np.where(e + 0.5 * (m0 + m1) * d > 0, budget.a_plus, budget.a_minus)
        al, be = (a @ e) / rhs - keep, (a @ d) / rhs  # constraint c: al + μ be <= 0
        if (al[be == 0] > 0).any():
            continue
        neg, pos = be < 0, be > 0
        lo = max(m0, float((-al[neg] / be[neg]).max())) if neg.any() else m0
        hi = min(m1, float((-al[pos] / be[pos]).min())) if pos.any() else m1
        if lo <= hi:
            return float(lo)
    return 1.0


class KeptPath(LivePath):
    """A live path whose outputs pass through a :class:`CropKeeper` of the same look-ahead (``see`` and
    ``reads_video`` forwarded to it). Its counts are the keeper's: ``pulled``, the frames whose share toward the
    anchor is not 0 (it falls back slowly, so most frames after the first pull) or that the last guard pulled."""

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

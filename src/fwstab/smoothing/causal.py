"""A causal classical smoother for the online setting: a fixed-lag slerp low-pass.

Frame ``t`` may use the real path up to frame ``t + L`` (``lookahead = L`` frames of latency, 0 = strictly
causal). The forward pass is :class:`~fwstab.smoothing.plain3d.Plain3D`'s (``s_k = slerp(s_{k-1}, q_k, α_k)``,
``α_k = 1 - exp(-Δt_k / τ)``), which at frame ``k`` has seen only frames ``..k``; then, for every ``t``, the
backward pass of Plain 3D runs over the ``L`` frames ``t + L -> t`` only, starting from the forward state at
``t + L``. ``L = 0`` is the one-sided exponential low-pass (lags by about ``τ``); as ``L`` grows it tends to
Plain 3D itself. Changing the real path after frame ``t + L`` never changes the output at ``t``
(tested). :meth:`Causal.stream` computes the same output fed the path in chunks (a live mode's interface,
:class:`~fwstab.smoothing.base.PathStream`): frame ``t`` is returned once frame ``t + L`` has arrived,
bit-identical to :meth:`Causal.smooth` on the whole path (tested for any chunking).
"""

from __future__ import annotations

import numpy as np

from fwstab.geometry.rotations import SignCarry
from fwstab.smoothing.base import PathStream, Smoother, alpha_from_tau, as_path, slerp_pass, step_dt


def _slerp_rows(a: np.ndarray, b: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Row-wise ``slerp(a, b, α)`` (``b`` flipped onto ``a``'s hemisphere)."""
    b = np.where(np.einsum("ij,ij->i", a, b)[:, None] < 0, -b, b)
    theta = 2.0 * np.arctan2(np.linalg.norm(a - b, axis=1), np.linalg.norm(a + b, axis=1))
    small = theta < 1e-9
    st = np.where(small, 1.0, np.sin(theta))
    wa = np.where(small, 1.0 - alpha, np.sin((1.0 - alpha) * theta) / st)
    wb = np.where(small, alpha, np.sin(alpha * theta) / st)
    out = wa[:, None] * a + wb[:, None] * b
    return out / np.linalg.norm(out, axis=1, keepdims=True)


class Causal(Smoother):
    """Forward slerp smoothing with time constant ``time_constant`` (s), then a backward pass over the
    ``lookahead`` frames each output may wait for; ``time_constant <= 0`` returns the input."""

    def __init__(self, time_constant: float = 0.25, lookahead: int = 0) -> None:
        if int(lookahead) < 0:
            raise ValueError(f"lookahead must be >= 0 frames, got {lookahead}")
        self.time_constant, self.lookahead = float(time_constant), int(lookahead)

    def smooth(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray:
        t, q = as_path(t, q_real)
        n = len(q)
        if self.time_constant <= 0 or n < 2:
            return q
        fwd = slerp_pass(q, alpha_from_tau(step_dt(t), self.time_constant))
        return _backward(t, fwd, np.arange(n), self.lookahead, self.time_constant, n)

    def stream(self) -> CausalStream:
        return CausalStream(self.time_constant, self.lookahead)

    def __repr__(self) -> str:
        return f"Causal(time_constant={self.time_constant}, lookahead={self.lookahead})"


def _backward(t: np.ndarray, fwd: np.ndarray, idx: np.ndarray, L: int, tau: float, n: int) -> np.ndarray:
    """The fixed-lag backward pass for the frames ``idx`` of the forward path ``fwd`` at times ``t`` (local
    arrays; ``n``: how many frames there are in total, or more while the path goes on)."""
    if not L:
        return fwd[idx]
    a_bwd = alpha_from_tau(step_dt(t, reverse=True), tau)  # α used stepping into k backwards
    last = len(fwd) - 1
    s = fwd[np.minimum(idx + L, last)]
    for j in range(L - 1, -1, -1):
        k = idx + j
        live = k < n - 1  # frames whose window reaches past the clip's end start later (at n - 1)
        kk = np.minimum(k, last)
        s = np.where(live[:, None], _slerp_rows(s, fwd[kk], np.where(live, a_bwd[kk], 0.0)), s)
    return s


class CausalStream(PathStream):
    """:class:`Causal` fed the path in chunks (:class:`~fwstab.smoothing.base.PathStream`): the forward
    state carries over, the last ``lookahead + 1`` forward frames and their times are kept."""

    def __init__(self, time_constant: float, lookahead: int) -> None:
        self.time_constant, self.lookahead = float(time_constant), int(lookahead)
        self._t = np.empty(0)  # times and forward states of the frames not returned yet
        self._fwd = np.empty((0, 4))
        self._last: tuple[float, np.ndarray] | None = None  # last time, forward state
        self._signs = SignCarry()
        self._raw = np.empty((0, 4))  # the input rows themselves (returned as is for time_constant <= 0 / n < 2)
        self._n = 0

    def push(self, t: np.ndarray, q: np.ndarray) -> np.ndarray:
        t, q = as_path(t, q)
        if not len(t):
            return np.empty((0, 4))
        if self._last is not None:
            t0, s0 = self._last
            if not t[0] > t0:
                raise ValueError("frame times must be strictly increasing")
        q = self._signs(q)  # sign continuity across the chunks, as as_path over the whole path
        if self.time_constant <= 0:
            self._last = (float(t[-1]), q[-1])
            self._n += len(t)
            return q
        if self._last is None:
            fwd = slerp_pass(q, alpha_from_tau(step_dt(t), self.time_constant))
        else:
            alpha = alpha_from_tau(np.diff(np.concatenate([[t0], t])), self.time_constant)
            fwd = slerp_pass(np.concatenate([s0[None], q]), np.concatenate([[0.0], alpha]))[1:]
        self._last = (float(t[-1]), fwd[-1])
        self._n += len(t)
        self._t, self._fwd = np.concatenate([self._t, t]), np.concatenate([self._fwd, fwd])
        if self._n == len(t):
            self._raw = q[:1]  # a path of one frame is returned as is
        ready = len(self._t) - self.lookahead
        if ready <= 0:
            return np.empty((0, 4))
        out = _backward(self._t, self._fwd, np.arange(ready), self.lookahead, self.time_constant, np.inf)
        self._t, self._fwd = self._t[ready:], self._fwd[ready:]
        return out

    def peek(self) -> np.ndarray:
        """The frames pushed but not returned yet, as if the path ended now (what :meth:`finish` would return),
        the state unchanged: a live consumer's provisional values of frames still inside the look-ahead."""
        if self.time_constant <= 0 or not len(self._t):
            return np.empty((0, 4))
        if self._n < 2:
            return self._raw
        return _backward(self._t, self._fwd, np.arange(len(self._t)), self.lookahead, self.time_constant, len(self._t))

    def finish(self) -> np.ndarray:
        if self.time_constant <= 0 or not len(self._t):
            return np.empty((0, 4))
        if self._n < 2:
            return self._raw
        out = _backward(self._t, self._fwd, np.arange(len(self._t)), self.lookahead, self.time_constant, len(self._t))
        self._t, self._fwd = self._t[:0], self._fwd[:0]
        return out


def _backward_many(
    t: np.ndarray, fwds: list[np.ndarray], idx: np.ndarray, L: int, taus: list[float], n: float
) -> list[np.ndarray]:
    """:func:`_backward` of several forward paths on the same times ``t`` (time constants ``taus``) in one pass:
    the rows of all paths stepped together, the same values (row-wise arithmetic)."""
    if not L:
        return [f[idx] for f in fwds]
    m, last = len(idx), len(t) - 1
    a_bwd = [alpha_from_tau(step_dt(t, reverse=True), tau) for tau in taus]
    s = np.concatenate([f[np.minimum(idx + L, last)] for f in fwds])
    for j in range(L - 1, -1, -1):
        k = idx + j
        live = k < n - 1
        kk = np.minimum(k, last)
        lv = np.tile(live, len(fwds))
        alpha = np.concatenate([np.where(live, a[kk], 0.0) for a in a_bwd])
        s = np.where(lv[:, None], _slerp_rows(s, np.concatenate([f[kk] for f in fwds]), alpha), s)
    return [s[i * m : (i + 1) * m] for i in range(len(fwds))]


def _in_step(streams: list[CausalStream]) -> bool:
    """Whether ``streams`` can be stepped together: the same look-ahead and frames, all smoothing."""
    a = streams[0]
    return all(
        s.lookahead == a.lookahead and s.time_constant > 0 and s._n == a._n and np.array_equal(s._t, a._t)
        for s in streams
    )


def push_many(streams: list[CausalStream], t: np.ndarray, q: np.ndarray) -> list[np.ndarray]:
    """Each stream's :meth:`CausalStream.push` of the same chunk, the same values; streams fed in lockstep (the
    same look-ahead and frames, as a live consumer's prior and bank) share the backward pass's work."""
    if len(streams) < 2 or not _in_step(streams) or not streams[0]._n:
        return [s.push(t, q) for s in streams]
    t, q = as_path(t, q)
    a = streams[0]
    if not len(t) or not t[0] > a._last[0]:
        return [s.push(t, q) for s in streams]
    for s in streams:  # the forward pass and the bookkeeping of CausalStream.push, per stream
        qs = s._signs(q)
        t0, s0 = s._last
        alpha = alpha_from_tau(np.diff(np.concatenate([[t0], t])), s.time_constant)
        fwd = slerp_pass(np.concatenate([s0[None], qs]), np.concatenate([[0.0], alpha]))[1:]
        s._last = (float(t[-1]), fwd[-1])
        s._n += len(t)
        s._t, s._fwd = np.concatenate([s._t, t]), np.concatenate([s._fwd, fwd])
    ready = len(a._t) - a.lookahead
    if ready <= 0:
        return [np.empty((0, 4)) for _ in streams]
    outs = _backward_many(
        a._t, [s._fwd for s in streams], np.arange(ready), a.lookahead, [s.time_constant for s in streams], np.inf
    )
    for s in streams:
        s._t, s._fwd = s._t[ready:], s._fwd[ready:]
    return outs


def peek_many(streams: list[CausalStream]) -> list[np.ndarray]:
    """Each stream's :meth:`CausalStream.peek`, the same values, the work shared as in :func:`push_many`."""
    if len(streams) < 2 or not _in_step(streams) or streams[0]._n < 2 or not len(streams[0]._t):
        return [s.peek() for s in streams]
    a = streams[0]
    fwds = [s._fwd for s in streams]
    return _backward_many(a._t, fwds, np.arange(len(a._t)), a.lookahead, [s.time_constant for s in streams], len(a._t))

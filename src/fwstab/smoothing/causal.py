"""A causal classical smoother for the online setting: a fixed-lag slerp low-pass.

Frame ``t`` may use the real path up to frame ``t + L`` (``lookahead = L`` frames of latency, 0 = strictly
causal). The forward pass is :class:`~fwstab.smoothing.plain3d.Plain3D`'s (``s_k = slerp(s_{k-1}, q_k, α_k)``,
``α_k = 1 - exp(-Δt_k / τ)``), which at frame ``k`` has seen only frames ``..k``; then, for every ``t``, the
backward pass of Plain 3D runs over the ``L`` frames ``t + L -> t`` only, starting from the forward state at
``t + L``. ``L = 0`` is the one-sided exponential low-pass (lags by about ``τ``); as ``L`` grows it tends to
Plain 3D itself. Changing the real path after frame ``t + L`` never changes the output at ``t``
(tested).
"""

from __future__ import annotations

import numpy as np

from fwstab.smoothing.base import Smoother, alpha_from_tau, as_path, slerp_pass, step_dt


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


class FixedLag(Smoother):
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
        if not self.lookahead:
            return fwd
        a_bwd = alpha_from_tau(step_dt(t, reverse=True), self.time_constant)  # α used stepping into k backwards
        idx = np.arange(n)
        s = fwd[np.minimum(idx + self.lookahead, n - 1)]
        for j in range(self.lookahead - 1, -1, -1):
            k = idx + j
            live = k < n - 1  # frames whose window reaches past the clip's end start later (at n - 1)
            kk = np.minimum(k, n - 1)
            s = np.where(live[:, None], _slerp_rows(s, fwd[kk], np.where(live, a_bwd[kk], 0.0)), s)
        return s

    def __repr__(self) -> str:
        return f"FixedLag(time_constant={self.time_constant}, lookahead={self.lookahead})"

"""Gyroflow's "Plain 3D" smoothing: forward + backward slerp exponential smoothing with one time constant.

``α_k = 1 - exp(-Δt_k / τ)``; forward ``s_0 = q_0``, ``s_k = slerp(s_{k-1}, q_k, α_k)``; then the same
recursion backwards over the forward result, starting from its last sample (see
:mod:`fwstab.smoothing.base`). For a rotation about a fixed axis this is the zero-phase low-pass with the
symmetric kernel ``∝ (1 - α)^{|n|}``: each pass attenuates a sinusoid of frequency ``f`` by
``1 / sqrt(1 + (2π f τ)²)`` (continuous-time approximation), the pair by the square of that, with no lag. The
price is a lag-free but wide crop: the virtual camera strays up to a few ``τ`` times the angular rate from the
real one during pans. SPEC 9 default ``τ = 0.25`` s (Gyroflow's default too).
"""

from __future__ import annotations

import numpy as np

from fwstab.smoothing.base import Smoother, alpha_from_tau, as_path, check_limit, forward_backward, slerp_pass, step_dt


class Plain3D(Smoother):
    """Forward + backward slerp exponential smoothing with time constant ``time_constant`` (s);
    ``time_constant <= 0`` returns the input."""

    def __init__(self, time_constant: float = 0.25) -> None:
        self.time_constant = float(time_constant)

    def forward(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray:
        """The forward pass alone (causal; lags by about ``τ``)."""
        t, q = as_path(t, q_real)
        return slerp_pass(q, alpha_from_tau(step_dt(t), self.time_constant))

    limits_smoothing = True

    def smooth(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray:
        t, q = as_path(t, q_real)
        if self.time_constant <= 0 or len(q) < 2:
            return q
        return forward_backward(t, q, self.time_constant)

    def smooth_limited(self, t: np.ndarray, q_real: np.ndarray, limit: np.ndarray) -> np.ndarray:
        """The time constant of the step into frame ``k`` is ``τ limit_k``."""
        t, q = as_path(t, q_real)
        c = check_limit(limit, len(q))
        if self.time_constant <= 0 or len(q) < 2:
            return q
        return forward_backward(t, q, self.time_constant * c)

    def __repr__(self) -> str:
        return f"Plain3D(time_constant={self.time_constant})"

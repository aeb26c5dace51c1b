"""Heads (SPEC 5.7): per step a unit quaternion ``Δ_t`` for the virtual camera relative to the real one,
``v_t = r_t ⊗ Δ_t``. The last layer is zero-initialised and added to the identity, so an untrained network
predicts no correction (``Δ = 1``, virtual = real).

- :class:`LstmHead`: an LSTM over the fused sequence (optionally bidirectional: the offline setting), then a
  linear layer to a rotation vector. ``lookahead = L`` (causal LSTM only) delays the output by ``L`` steps:
  the correction of step ``t`` is read from the LSTM state after step ``t + L``, so it has seen the inputs of
  frames ``..t+L`` (each step's input already holds the flow / IMU of the interval ``t -> t+1``); the sequence
  is padded with ``L`` zero steps at its end (``lookahead_mode = "delay"``). ``lookahead_mode = "stack"``
  instead feeds step ``t`` the inputs of steps ``t .. t+L`` concatenated (zeros beyond the window's end), so
  the output stays aligned with the state that integrated frame ``t``. ``L = 0`` is the paper's head (one
  interval ahead); both modes see exactly the frames ``..t+L``.
- :class:`FcHead` (ablation "fc_head"): FC layers per step only (no temporal model).

Both heads take ``extra = K`` (set by the network when it mixes a bank of K classical paths, ``model.bank``):
the output is then ``(B, T, 4 + K)``, the quaternion followed by K mixing weights (zero-initialised too, bounded
to ``±2``). ``smooth_sigma > 0`` (frames) low-passes the raw outputs (rotation vector and weights) along time
with a Gaussian before they become a rotation: the correction cannot add frame-to-frame noise of its own (a
per-frame output of 0.001 rad of noise is already ~3.4 deg/s of jitter at 60 fps). The Gaussian reaches
``3 sigma`` steps ahead (offline); ``smooth_mode = "causal"`` uses a past-only exponential kernel (time
constant ``smooth_sigma`` steps) instead, which adds no look-ahead (the online setting).

``raw = R`` (set by the network when it corrects the real path, ``model.correction``) appends ``R`` more outputs
that are *not* low-passed (zero-initialised, bounded to ``±raw_max``): the correction of the real camera itself
must follow the gyro's errors, which change from one frame to the next.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from fwstab.geometry.quaternion import quat_exp


def causal_smooth(x: torch.Tensor, tau: float) -> torch.Tensor:
    """``x (B, T, C)`` low-passed along ``T`` by a one-sided (past-only) exponential kernel ``∝ exp(-k / tau)``,
    ``k = 0 .. 4 tau`` steps, normalised (the first steps replicate ``x_0``; ``tau <= 0``: unchanged)."""
    if tau <= 0 or x.shape[1] < 2:
        return x
    rad = max(1, int(math.ceil(4.0 * tau)))
    k = torch.exp(-torch.arange(rad, -1, -1, dtype=x.dtype, device=x.device) / tau)  # oldest .. newest
    k = (k / k.sum()).reshape(1, 1, -1).repeat(x.shape[2], 1, 1)
    y = nn.functional.pad(x.transpose(1, 2), (rad, 0), mode="replicate")
    return nn.functional.conv1d(y, k, groups=x.shape[2]).transpose(1, 2)


def gaussian_smooth(x: torch.Tensor, sigma: float) -> torch.Tensor:
    """``x (B, T, C)`` low-passed along ``T`` by a normalised Gaussian of ``sigma`` steps (edges replicated;
    ``sigma <= 0``: unchanged)."""
    if sigma <= 0 or x.shape[1] < 2:
        return x
    rad = max(1, int(math.ceil(3.0 * sigma)))
    k = torch.arange(-rad, rad + 1, dtype=x.dtype, device=x.device)
    k = torch.exp(-0.5 * (k / sigma) ** 2)
    k = (k / k.sum()).reshape(1, 1, -1).repeat(x.shape[2], 1, 1)
    y = x.transpose(1, 2)
    y = nn.functional.pad(y, (rad, rad), mode="replicate")
    return nn.functional.conv1d(y, k, groups=x.shape[2]).transpose(1, 2)


class _ToQuat(nn.Module):
    def __init__(
        self,
        dim: int,
        max_angle: float = 0.5,
        extra: int = 0,
        smooth_sigma: float = 0.0,
        smooth_mode: str = "gaussian",
        raw: int = 0,
        raw_max: float = 0.05,
    ) -> None:
        super().__init__()
        if extra < 0 or smooth_sigma < 0 or raw < 0 or not raw_max > 0:
            raise ValueError(f"extra, smooth_sigma, raw must be >= 0 and raw_max > 0, got {extra}, {smooth_sigma}")
        if smooth_mode not in ("gaussian", "causal"):
            raise ValueError(f"smooth_mode must be 'gaussian' or 'causal', got {smooth_mode!r}")
        self.smooth = gaussian_smooth if smooth_mode == "gaussian" else causal_smooth
        self.lin = nn.Linear(dim, 3 + extra + raw)
        nn.init.zeros_(self.lin.weight)
        nn.init.zeros_(self.lin.bias)
        self.max_angle, self.extra, self.smooth_sigma = max_angle, int(extra), float(smooth_sigma)
        self.raw, self.raw_max = int(raw), float(raw_max)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = self.lin(x)
        n = 3 + self.extra
        y = self.smooth(z[..., :n], self.smooth_sigma)
        rotvec = self.max_angle * torch.tanh(y[..., :3] / self.max_angle)
        parts = [quat_exp(rotvec)]
        if self.extra:
            parts.append(2.0 * torch.tanh(y[..., 3:] / 2.0))
        if self.raw:
            parts.append(self.raw_max * torch.tanh(z[..., n:] / self.raw_max))
        return parts[0] if len(parts) == 1 else torch.cat(parts, dim=-1)


class LstmHead(nn.Module):
    def __init__(
        self,
        in_dim: int,
        hidden: int = 128,
        layers: int = 2,
        bidirectional: bool = False,
        lookahead: int = 0,
        lookahead_mode: str = "delay",
        extra: int = 0,
        smooth_sigma: float = 0.0,
        smooth_mode: str = "gaussian",
        raw: int = 0,
        raw_max: float = 0.05,
    ) -> None:
        super().__init__()
        if lookahead < 0:
            raise ValueError(f"lookahead must be >= 0, got {lookahead}")
        if lookahead and bidirectional:
            raise ValueError("lookahead applies to the causal head; a bidirectional head sees the whole window")
        if lookahead_mode not in ("delay", "stack"):
            raise ValueError(f"lookahead_mode must be 'delay' or 'stack', got {lookahead_mode!r}")
        self.lookahead, self.lookahead_mode = int(lookahead), lookahead_mode
        stack = lookahead if lookahead_mode == "stack" else 0
        self.lstm = nn.LSTM(
            in_dim * (1 + stack), hidden, num_layers=layers, batch_first=True, bidirectional=bidirectional
        )
        self.out = _ToQuat(
            hidden * (2 if bidirectional else 1),
            extra=extra,
            smooth_sigma=smooth_sigma,
            smooth_mode=smooth_mode,
            raw=raw,
            raw_max=raw_max,
        )

    def stacked(self, x: torch.Tensor) -> torch.Tensor:
        """The LSTM's input of ``lookahead_mode = "stack"``: step ``t`` holds steps ``t .. t + L`` (zeros beyond)."""
        L, T = self.lookahead, x.shape[1]
        xp = torch.cat([x, x.new_zeros(x.shape[0], L, x.shape[2])], dim=1)
        return torch.cat([xp[:, i : i + T] for i in range(L + 1)], dim=-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        L = self.lookahead
        if L and self.lookahead_mode == "stack":
            return self.out(self.lstm(self.stacked(x))[0])
        if L:
            x = torch.cat([x, x.new_zeros(x.shape[0], L, x.shape[2])], dim=1)
            return self.out(self.lstm(x)[0][:, L:])
        return self.out(self.lstm(x)[0])


class FcHead(nn.Module):
    def __init__(
        self,
        in_dim: int,
        hidden: int = 128,
        layers: int = 2,
        extra: int = 0,
        smooth_sigma: float = 0.0,
        smooth_mode: str = "gaussian",
        raw: int = 0,
        raw_max: float = 0.05,
    ) -> None:
        super().__init__()
        mods: list[nn.Module] = []
        d = in_dim
        for _ in range(layers):
            mods += [nn.Linear(d, hidden), nn.ReLU(inplace=True)]
            d = hidden
        self.net = nn.Sequential(*mods)
        self.out = _ToQuat(d, extra=extra, smooth_sigma=smooth_sigma, smooth_mode=smooth_mode, raw=raw, raw_max=raw_max)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(self.net(x))

"""Heads (SPEC 5.7): per step a unit quaternion ``Δ_t`` for the virtual camera relative to the real one,
``v_t = r_t ⊗ Δ_t``. The last layer is zero-initialised and added to the identity, so an untrained network
predicts no correction (``Δ = 1``, virtual = real).

- :class:`LstmHead`: an LSTM over the fused sequence (optionally bidirectional: the offline setting), then a
  linear layer to a rotation vector. ``lookahead = L`` (causal LSTM only) delays the output by ``L`` steps:
  the correction of step ``t`` is read from the LSTM state after step ``t + L``, so it has seen the inputs of
  frames ``..t+L`` (each step's input already holds the flow / IMU of the interval ``t -> t+1``); the sequence
  is padded with ``L`` zero steps at its end. ``L = 0`` is the paper's head (one interval ahead).
- :class:`FcHead` (ablation "fc_head"): FC layers per step only (no temporal model).
"""

from __future__ import annotations

import torch
from torch import nn

from fwstab.geometry.quaternion import quat_exp


class _ToQuat(nn.Module):
    def __init__(self, dim: int, max_angle: float = 0.5) -> None:
        super().__init__()
        self.lin = nn.Linear(dim, 3)
        nn.init.zeros_(self.lin.weight)
        nn.init.zeros_(self.lin.bias)
        self.max_angle = max_angle

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        rotvec = self.max_angle * torch.tanh(self.lin(x) / self.max_angle)
        return quat_exp(rotvec)


class LstmHead(nn.Module):
    def __init__(
        self, in_dim: int, hidden: int = 128, layers: int = 2, bidirectional: bool = False, lookahead: int = 0
    ) -> None:
        super().__init__()
        if lookahead < 0:
            raise ValueError(f"lookahead must be >= 0, got {lookahead}")
        if lookahead and bidirectional:
            raise ValueError("lookahead applies to the causal head; a bidirectional head sees the whole window")
        self.lstm = nn.LSTM(in_dim, hidden, num_layers=layers, batch_first=True, bidirectional=bidirectional)
        self.out = _ToQuat(hidden * (2 if bidirectional else 1))
        self.lookahead = int(lookahead)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        L = self.lookahead
        if L:
            x = torch.cat([x, x.new_zeros(x.shape[0], L, x.shape[2])], dim=1)
            return self.out(self.lstm(x)[0][:, L:])
        return self.out(self.lstm(x)[0])


class FcHead(nn.Module):
    def __init__(self, in_dim: int, hidden: int = 128, layers: int = 2) -> None:
        super().__init__()
        mods: list[nn.Module] = []
        d = in_dim
        for _ in range(layers):
            mods += [nn.Linear(d, hidden), nn.ReLU(inplace=True)]
            d = hidden
        self.net = nn.Sequential(*mods)
        self.out = _ToQuat(d)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(self.net(x))

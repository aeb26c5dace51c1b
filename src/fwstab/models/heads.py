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
        self,
        in_dim: int,
        hidden: int = 128,
        layers: int = 2,
        bidirectional: bool = False,
        lookahead: int = 0,
        lookahead_mode: str = "delay",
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
        self.out = _ToQuat(hidden * (2 if bidirectional else 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        L = self.lookahead
        if L and self.lookahead_mode == "stack":
            T = x.shape[1]
            xp = torch.cat([x, x.new_zeros(x.shape[0], L, x.shape[2])], dim=1)
            return self.out(self.lstm(torch.cat([xp[:, i : i + T] for i in range(L + 1)], dim=-1))[0])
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

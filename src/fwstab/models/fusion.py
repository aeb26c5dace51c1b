"""Fusion of flow and IMU features (SPEC 5.6).

- :class:`CrossAttentionFusion`: two branches ``softmax(Q K^T / sqrt(d)) V`` over the ``T`` steps, one with
  ``Q = f_v, K = V = f_i`` and one with ``Q = f_i, K = V = f_v``; each output (plus its query, residual) is
  down-projected to ``d / 2`` and the two are concatenated to ``(B, T, d)``. ``lookahead = None`` (the
  paper, offline): every step attends to the whole window; ``lookahead = L``: step ``t`` attends to steps
  ``<= t + L`` only (the online setting; 0 = causal).
- :class:`ConcatFusion` (ablation "concat"): plain concatenation of ``f_v`` and ``f_i`` through FC layers.
"""

from __future__ import annotations

import math

import torch
from torch import nn


class _CrossAttention(nn.Module):
    def __init__(self, dim: int, lookahead: int | None = None) -> None:
        super().__init__()
        self.q, self.k, self.v = nn.Linear(dim, dim), nn.Linear(dim, dim), nn.Linear(dim, dim)
        self.scale = 1.0 / math.sqrt(dim)
        self.lookahead = lookahead

    def forward(self, query: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        logits = self.q(query) @ self.k(context).transpose(1, 2) * self.scale
        if self.lookahead is not None:
            T = logits.shape[-1]
            i = torch.arange(T, device=logits.device)
            logits = logits.masked_fill(i[None, :] > i[:, None] + self.lookahead, float("-inf"))
        return query + torch.softmax(logits, dim=-1) @ self.v(context)


class CrossAttentionFusion(nn.Module):
    def __init__(self, dim: int = 128, lookahead: int | None = None) -> None:
        super().__init__()
        if lookahead is not None and lookahead < 0:
            raise ValueError(f"fusion lookahead must be >= 0 or null, got {lookahead}")
        self.v_from_i = _CrossAttention(dim, lookahead)
        self.i_from_v = _CrossAttention(dim, lookahead)
        self.down_v = nn.Sequential(nn.LayerNorm(dim), nn.Linear(dim, dim // 2))
        self.down_i = nn.Sequential(nn.LayerNorm(dim), nn.Linear(dim, dim // 2))
        self.out_dim = 2 * (dim // 2)

    def forward(self, f_v: torch.Tensor, f_i: torch.Tensor) -> torch.Tensor:
        a = self.down_v(self.v_from_i(f_v, f_i))
        b = self.down_i(self.i_from_v(f_i, f_v))
        return torch.cat([a, b], dim=-1)


class ConcatFusion(nn.Module):
    def __init__(self, dim: int = 128) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(2 * dim, dim), nn.ReLU(inplace=True), nn.Linear(dim, dim))
        self.out_dim = dim

    def forward(self, f_v: torch.Tensor, f_i: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([f_v, f_i], dim=-1))

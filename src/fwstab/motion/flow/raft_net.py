"""The RAFT network (Teed & Deng, "RAFT: Recurrent All-Pairs Field Transforms for Optical Flow", ECCV 2020)
in pure torch, with the module layout and parameter names of torchvision's
``torchvision.models.optical_flow.raft_large`` / ``raft_small`` so that their state dicts load as they are
(the checkpoint loading and the flow backend are in :mod:`fwstab.motion.flow.raft`). Written from the paper
and torchvision's published layout:

- feature encoder (instance norm) on both frames and context encoder (batch norm for large, none for small)
  on the first, each downsampling by 8 (a 7x7 stride-2 stem, three stages of two residual / bottleneck
  blocks with strides 1, 2, 2, a 1x1 projection);
- all-pairs correlation ``<f1(x), f2(y)> / sqrt(C)`` at 1/8 resolution, average-pooled over the second
  frame's dimensions into a 4-level pyramid; per iteration, a ``(2r+1)^2`` window around the current match
  is sampled bilinearly from each level (channel order: the x offset is the slow index, as torchvision);
- a ConvGRU update block (separable 1x5 + 5x1 GRUs for large, one 3x3 GRU for small) fed by a motion
  encoder of the correlation features and the current flow, with a flow head predicting the update;
- convex upsampling to full resolution with a predicted 9-neighbour mask (large), bilinear (small).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

_BLOCK_NAMES = ("residual", "bottleneck")
_NORMS = ("instance", "batch", "none")


@dataclass(frozen=True)
class RaftArch:
    """Hyper-parameters of a RAFT model (defaults: torchvision's ``raft_large``)."""

    feature_layers: tuple[int, ...] = (64, 64, 96, 128, 256)
    feature_block: str = "residual"  # residual | bottleneck
    feature_norm: str = "instance"  # instance | batch | none
    context_layers: tuple[int, ...] = (64, 64, 96, 128, 256)
    context_block: str = "residual"
    context_norm: str = "batch"
    corr_levels: int = 4
    corr_radius: int = 4
    motion_corr_layers: tuple[int, ...] = (256, 192)
    motion_flow_layers: tuple[int, ...] = (128, 64)
    motion_out: int = 128
    hidden: int = 128
    gru_kernels: tuple[tuple[int, int], ...] = ((1, 5), (5, 1))
    flow_head_hidden: int = 256
    mask_predictor: bool = True
    mask_hidden: int = 256

    def __post_init__(self) -> None:
        if len(self.feature_layers) != 5 or len(self.context_layers) != 5:
            raise ValueError("RAFT encoders need 5 layer widths (stem, 3 stages, output)")
        if self.context_layers[-1] <= self.hidden:
            raise ValueError(
                f"context encoder output ({self.context_layers[-1]}) must exceed the hidden size ({self.hidden})"
            )
        if len(self.motion_corr_layers) not in (1, 2) or len(self.motion_flow_layers) != 2:
            raise ValueError("motion encoder: 1 or 2 correlation layers and 2 flow layers")
        if len(self.gru_kernels) not in (1, 2):
            raise ValueError("1 or 2 ConvGRU kernels")
        for b in (self.feature_block, self.context_block):
            if b not in _BLOCK_NAMES:
                raise ValueError(f"unknown RAFT block {b!r} (known: {', '.join(_BLOCK_NAMES)})")
        for n in (self.feature_norm, self.context_norm):
            if n not in _NORMS:
                raise ValueError(f"unknown RAFT norm {n!r} (known: {', '.join(_NORMS)})")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        return {
            k: ([list(x) if isinstance(x, tuple) else x for x in v] if isinstance(v, tuple) else v)
            for k, v in d.items()
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RaftArch:
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown RAFT arch keys {sorted(unknown)}")
        kw: dict[str, Any] = {}
        for k, v in d.items():
            if k == "gru_kernels":
                v = tuple(tuple(int(a) for a in kk) for kk in v)
            elif isinstance(v, (list, tuple)):
                v = tuple(int(a) for a in v)
            kw[k] = v
        return cls(**kw)


ARCHS: dict[str, RaftArch] = {
    "large": RaftArch(),
    "small": RaftArch(
        feature_layers=(32, 32, 64, 96, 128),
        feature_block="bottleneck",
        feature_norm="instance",
        context_layers=(32, 32, 64, 96, 160),
        context_block="bottleneck",
        context_norm="none",
        corr_levels=4,
        corr_radius=3,
        motion_corr_layers=(96,),
        motion_flow_layers=(64, 32),
        motion_out=82,
        hidden=96,
        gru_kernels=((3, 3),),
        flow_head_hidden=128,
        mask_predictor=False,
    ),
}


def _norm(kind: str, ch: int) -> nn.Module | None:
    if kind == "instance":
        return nn.InstanceNorm2d(ch)  # affine=False, no running stats: no parameters (as torchvision)
    if kind == "batch":
        return nn.BatchNorm2d(ch)
    return None


class ConvNormAct(nn.Sequential):
    """conv -> [norm] -> [ReLU] as an ``nn.Sequential`` (index 0 conv, 1 norm when present): the parameter
    names of torchvision's ``Conv2dNormActivation``."""

    def __init__(self, cin: int, cout: int, kernel: int, stride: int = 1, norm: str = "none", act: bool = True) -> None:
        layers: list[nn.Module] = [nn.Conv2d(cin, cout, kernel, stride=stride, padding=(kernel - 1) // 2, bias=True)]
        n = _norm(norm, cout)
        if n is not None:
            layers.append(n)
        if act:
            layers.append(nn.ReLU(inplace=True))
        super().__init__(*layers)


class ResidualBlock(nn.Module):
    """Two 3x3 conv-norm-ReLU with a (projected when strided) skip and a final ReLU."""

    def __init__(self, cin: int, cout: int, norm: str, stride: int = 1) -> None:
        super().__init__()
        self.convnormrelu1 = ConvNormAct(cin, cout, 3, stride, norm)
        self.convnormrelu2 = ConvNormAct(cout, cout, 3, 1, norm)
        self.downsample = nn.Identity() if stride == 1 else ConvNormAct(cin, cout, 1, stride, norm, act=False)
        self.relu = nn.ReLU(inplace=True)

    def forward(self, x: Tensor) -> Tensor:
        return self.relu(self.downsample(x) + self.convnormrelu2(self.convnormrelu1(x)))


class BottleneckBlock(nn.Module):
    """1x1 (cout/4) -> 3x3 (cout/4, strided) -> 1x1 (cout), skip projected when strided, final ReLU."""

    def __init__(self, cin: int, cout: int, norm: str, stride: int = 1) -> None:
        super().__init__()
        mid = cout // 4
        self.convnormrelu1 = ConvNormAct(cin, mid, 1, 1, norm)
        self.convnormrelu2 = ConvNormAct(mid, mid, 3, stride, norm)
        self.convnormrelu3 = ConvNormAct(mid, cout, 1, 1, norm)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = nn.Identity() if stride == 1 else ConvNormAct(cin, cout, 1, stride, norm, act=False)

    def forward(self, x: Tensor) -> Tensor:
        y = self.convnormrelu3(self.convnormrelu2(self.convnormrelu1(x)))
        return self.relu(self.downsample(x) + y)


_BLOCKS: dict[str, type[nn.Module]] = {"residual": ResidualBlock, "bottleneck": BottleneckBlock}


class FeatureEncoder(nn.Module):
    """Image -> features at 1/8 resolution (used as feature and as context encoder)."""

    def __init__(self, layers: Sequence[int], block: str, norm: str) -> None:
        super().__init__()
        B = _BLOCKS[block]
        self.convnormrelu = ConvNormAct(3, layers[0], 7, 2, norm)
        stages = []
        for i, stride in enumerate((1, 2, 2)):
            stages.append(
                nn.Sequential(B(layers[i], layers[i + 1], norm, stride), B(layers[i + 1], layers[i + 1], norm, 1))
            )
        self.layer1, self.layer2, self.layer3 = stages
        self.conv = nn.Conv2d(layers[3], layers[4], kernel_size=1)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x: Tensor) -> Tensor:
        return self.conv(self.layer3(self.layer2(self.layer1(self.convnormrelu(x)))))


class MotionEncoder(nn.Module):
    """Correlation features + current flow -> motion features (the flow itself appended last)."""

    def __init__(self, corr_ch: int, corr_layers: Sequence[int], flow_layers: Sequence[int], out: int) -> None:
        super().__init__()
        self.convcorr1 = ConvNormAct(corr_ch, corr_layers[0], 1)
        self.convcorr2 = ConvNormAct(corr_layers[0], corr_layers[1], 3) if len(corr_layers) == 2 else nn.Identity()
        self.convflow1 = ConvNormAct(2, flow_layers[0], 7)
        self.convflow2 = ConvNormAct(flow_layers[0], flow_layers[1], 3)
        self.conv = ConvNormAct(corr_layers[-1] + flow_layers[-1], out - 2, 3)

    def forward(self, flow: Tensor, corr: Tensor) -> Tensor:
        c = self.convcorr2(self.convcorr1(corr))
        f = self.convflow2(self.convflow1(flow))
        return torch.cat([self.conv(torch.cat([c, f], 1)), flow], 1)


class ConvGRU(nn.Module):
    def __init__(self, inp: int, hidden: int, kernel: tuple[int, int]) -> None:
        super().__init__()
        pad = (kernel[0] // 2, kernel[1] // 2)
        self.convz = nn.Conv2d(hidden + inp, hidden, kernel, padding=pad)
        self.convr = nn.Conv2d(hidden + inp, hidden, kernel, padding=pad)
        self.convq = nn.Conv2d(hidden + inp, hidden, kernel, padding=pad)

    def forward(self, h: Tensor, x: Tensor) -> Tensor:
        hx = torch.cat([h, x], 1)
        z = torch.sigmoid(self.convz(hx))
        r = torch.sigmoid(self.convr(hx))
        q = torch.tanh(self.convq(torch.cat([r * h, x], 1)))
        return (1 - z) * h + z * q


class RecurrentBlock(nn.Module):
    def __init__(self, inp: int, hidden: int, kernels: Sequence[tuple[int, int]]) -> None:
        super().__init__()
        self.convgru1 = ConvGRU(inp, hidden, tuple(kernels[0]))
        self.convgru2 = ConvGRU(inp, hidden, tuple(kernels[1])) if len(kernels) == 2 else None

    def forward(self, h: Tensor, x: Tensor) -> Tensor:
        h = self.convgru1(h, x)
        return h if self.convgru2 is None else self.convgru2(h, x)


class FlowHead(nn.Module):
    def __init__(self, cin: int, hidden: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, hidden, 3, padding=1)
        self.conv2 = nn.Conv2d(hidden, 2, 3, padding=1)
        self.relu = nn.ReLU(inplace=True)

    def forward(self, x: Tensor) -> Tensor:
        return self.conv2(self.relu(self.conv1(x)))


class UpdateBlock(nn.Module):
    def __init__(self, arch: RaftArch) -> None:
        super().__init__()
        corr_ch = arch.corr_levels * (2 * arch.corr_radius + 1) ** 2
        self.motion_encoder = MotionEncoder(corr_ch, arch.motion_corr_layers, arch.motion_flow_layers, arch.motion_out)
        ctx = arch.context_layers[-1] - arch.hidden
        self.recurrent_block = RecurrentBlock(arch.motion_out + ctx, arch.hidden, arch.gru_kernels)
        self.flow_head = FlowHead(arch.hidden, arch.flow_head_hidden)

    def forward(self, h: Tensor, context: Tensor, corr: Tensor, flow: Tensor) -> tuple[Tensor, Tensor]:
        x = torch.cat([context, self.motion_encoder(flow, corr)], 1)
        h = self.recurrent_block(h, x)
        return h, self.flow_head(h)


class MaskPredictor(nn.Module):
    """Hidden state -> convex-upsampling weights (8 x 8 sub-pixels x 9 neighbours), scaled by 0.25 as the
    original implementation."""

    def __init__(self, cin: int, hidden: int) -> None:
        super().__init__()
        self.convrelu = ConvNormAct(cin, hidden, 3)
        self.conv = nn.Conv2d(hidden, 8 * 8 * 9, 1)

    def forward(self, h: Tensor) -> Tensor:
        return 0.25 * self.conv(self.convrelu(h))


def _sample_abs(img: Tensor, xy: Tensor) -> Tensor:
    """Bilinear samples of ``img`` (N, C, h, w) at absolute pixel coordinates ``xy`` (N, ..., 2), zeros
    outside. (``align_corners=False`` with ``(2x + 1) / w - 1`` addresses pixel centres exactly like
    ``align_corners=True`` with ``2x / (w - 1) - 1``, and stays defined for a 1-pixel-wide level.)"""
    h, w = img.shape[-2:]
    gx = (2 * xy[..., 0] + 1) / w - 1
    gy = (2 * xy[..., 1] + 1) / h - 1
    return F.grid_sample(img, torch.stack([gx, gy], -1), mode="bilinear", padding_mode="zeros", align_corners=False)


class CorrPyramid:
    """All-pairs correlation of two feature maps, pooled into ``levels`` levels, indexed by windows."""

    def __init__(self, f1: Tensor, f2: Tensor, levels: int, radius: int) -> None:
        b, c, h, w = f1.shape
        corr = torch.bmm(f1.flatten(2).transpose(1, 2), f2.flatten(2)) / math.sqrt(c)  # (b, hw, hw)
        corr = corr.reshape(b * h * w, 1, h, w)
        self.levels = [corr]
        for _ in range(levels - 1):
            corr = F.avg_pool2d(corr, 2, stride=2)
            self.levels.append(corr)
        self.radius = radius
        r = torch.arange(-radius, radius + 1, dtype=f1.dtype, device=f1.device)
        # delta[a, b] = (r[a], r[b]) as (dx, dy): the x offset is the slow channel index (torchvision's order)
        dx, dy = torch.meshgrid(r, r, indexing="ij")
        self.delta = torch.stack([dx, dy], -1).view(1, 2 * radius + 1, 2 * radius + 1, 2)

    def __call__(self, coords: Tensor) -> Tensor:
        b, _, h, w = coords.shape
        centre = coords.permute(0, 2, 3, 1).reshape(b * h * w, 1, 1, 2)
        out = []
        for lvl, corr in enumerate(self.levels):
            s = _sample_abs(corr, centre / 2**lvl + self.delta)  # (bhw, 1, 2r+1, 2r+1)
            out.append(s.view(b, h, w, -1))
        return torch.cat(out, -1).permute(0, 3, 1, 2).contiguous()


def _coords_grid(b: int, h: int, w: int, device: torch.device, dtype: torch.dtype) -> Tensor:
    ys, xs = torch.meshgrid(
        torch.arange(h, device=device, dtype=dtype),
        torch.arange(w, device=device, dtype=dtype),
        indexing="ij",
    )
    return torch.stack([xs, ys], 0)[None].expand(b, 2, h, w).contiguous()


def convex_upsample(flow: Tensor, mask: Tensor | None) -> Tensor:
    """Flow at 1/8 resolution (b, 2, h, w) -> full resolution (b, 2, 8h, 8w), in full-resolution pixels:
    a softmax-weighted combination of the 3x3 coarse neighbours per sub-pixel, or bilinear without a mask."""
    b, _, h, w = flow.shape
    if mask is None:
        return 8 * F.interpolate(flow, size=(8 * h, 8 * w), mode="bilinear", align_corners=True)
    m = torch.softmax(mask.view(b, 1, 9, 8, 8, h, w), dim=2)
    nb = F.unfold(8 * flow, kernel_size=3, padding=1).view(b, 2, 9, 1, 1, h, w)
    up = (m * nb).sum(2)  # (b, 2, 8, 8, h, w)
    return up.permute(0, 1, 4, 2, 5, 3).reshape(b, 2, 8 * h, 8 * w)


class RAFT(nn.Module):
    """RAFT with torchvision's parameter names; ``forward`` returns the final full-resolution flow."""

    def __init__(self, arch: RaftArch | None = None) -> None:
        super().__init__()
        self.arch = arch = arch or RaftArch()
        self.feature_encoder = FeatureEncoder(arch.feature_layers, arch.feature_block, arch.feature_norm)
        self.context_encoder = FeatureEncoder(arch.context_layers, arch.context_block, arch.context_norm)
        self.update_block = UpdateBlock(arch)
        self.mask_predictor = MaskPredictor(arch.hidden, arch.mask_hidden) if arch.mask_predictor else None

    def forward(self, image1: Tensor, image2: Tensor, iterations: int = 12) -> Tensor:
        """Images ``(B, 3, H, W)`` in ``[-1, 1]``, ``H`` and ``W`` multiples of 8 -> flow ``(B, 2, H, W)``
        from image1 to image2."""
        b, _, h, w = image1.shape
        if h % 8 or w % 8:
            raise ValueError(f"RAFT input height and width must be multiples of 8, got {h}x{w}")
        fmaps = self.feature_encoder(torch.cat([image1, image2], 0))
        f1, f2 = fmaps.chunk(2, 0)
        corr = CorrPyramid(f1.float(), f2.float(), self.arch.corr_levels, self.arch.corr_radius)
        ctx = self.context_encoder(image1)
        hidden, context = torch.split(ctx, [self.arch.hidden, ctx.shape[1] - self.arch.hidden], 1)
        hidden, context = torch.tanh(hidden), torch.relu(context)
        coords0 = _coords_grid(b, h // 8, w // 8, image1.device, f1.dtype)
        coords1 = coords0.clone()
        for _ in range(int(iterations)):
            feats = corr(coords1)
            hidden, delta = self.update_block(hidden, context, feats, coords1 - coords0)
            coords1 = coords1 + delta
        mask = None if self.mask_predictor is None else self.mask_predictor(hidden)
        return convex_upsample(coords1 - coords0, mask)

"""The fusion network: encoders -> fusion -> head -> ``Δ (B, T, 4)``; ``virtual = base ⊗ Δ``.

``base`` is the real path ``r`` (the paper; ``prior = "none"``) or a classical prior path ``p`` (``prior =
"plain3d" | "gyroflow"``, computed by the windows on the whole clip): the head then predicts a residual
correction on top of the prior, and a zeroed head (the zero-initialised start) reproduces the prior exactly.

``real_path = True`` appends, per step, the real path relative to the window's reference (``log r_t``, rad,
times ``path_scale``) and the prior's correction (``log(r_t^-1 ⊗ p_t)``, zero without a prior) to the fused
features before the head: the head sees the path it must smooth instead of having to integrate the gyro.

``bank = K > 0`` (``model.bank``: K plain3d time constants, needs a prior): the windows also carry K more
classical paths ``b_k`` of different smoothing strength (whole clip), and the head outputs, per step, K mixing
weights ``w_k`` besides its rotation; the correction relative to the prior is
``exp(Σ_k w_k log(p^-1 ⊗ b_k)) ⊗ Δ``: the network chooses, frame by frame, how much more or less to smooth
than the prior (``w = 0``: the prior). Every ``b_k`` is smooth, so the mixture is as smooth as the weights.
``bank_per_axis = True`` (``model.bank_per_axis``, default off): the head outputs 3K weights ``w_ka`` instead,
one per member and rotation axis ``a`` (x pitch, y yaw, z roll of the prior's frame), and each axis of the
log-offset is mixed separately: ``exp(Σ_k w_k ⊙ log(p^-1 ⊗ b_k))`` (equal weights on the three axes: the
scalar mixture).

``inputs.repaired = True`` (``model.inputs.repaired``) appends, per step, the fractions of the frame interval
whose gyro the repair rebuilt from the video and whose fault it could not vouch for (the windows' ``repaired``,
2 channels) to the head's input: where the IMU was rebuilt, the network can lean on the flow.
``inputs.vision = True`` appends the windows' ``vision`` (4 channels: the flow-fitted rotation of each frame
pair minus the gyro's, as a rate in rad/s times ``vision_scale``, and whether the pair was measured): the
video's own say on the gyro, which the flow encoder would otherwise have to learn to read.

``correction = True`` (``model.correction``): besides ``Δ`` the head outputs, per step, a correction ``c_t`` of
the *real* camera, ``r̂_t = r_t ⊗ c_t`` (a rotation vector, each axis bounded to ``correction_max_deg``, not
low-passed): the gyro path's own error, which passes into the output whatever the smoother does.
:meth:`outputs` returns both; ``method=model`` warps from the corrected real camera (``c = 1``, zero-initialised:
the real camera as it is).
"""

from __future__ import annotations

import math

import torch
from torch import nn

from fwstab.geometry.quaternion import quat_conj, quat_exp, quat_log, quat_mul

PRIORS = ("none", "plain3d", "gyroflow", "causal", "lowpass")


class StabNet(nn.Module):
    """Composed from swappable parts (each a Hydra ``_target_``; fusion and head are built for the encoder
    width ``dim``, plus 6 (+ 3K with a bank) path channels with ``real_path``)."""

    def __init__(
        self,
        flow_encoder: nn.Module,
        imu_encoder: nn.Module,
        fusion,
        head,
        dim: int = 128,
        prior: str = "none",
        real_path: bool = False,
        path_scale: float = 4.0,
        bank: int = 0,
        bank_per_axis: bool = False,
        repaired_input: bool = False,
        vision_input: bool = False,
        vision_scale: float = 0.5,
        correction: bool = False,
        correction_max_deg: float = 3.0,
    ) -> None:
        super().__init__()
        if prior not in PRIORS:
            raise ValueError(f"unknown prior {prior!r} (known: {PRIORS})")
        if bank and prior == "none":
            raise ValueError(
                "model.bank mixes classical paths around a prior: set model.prior (lowpass | plain3d | gyroflow)"
            )
        self.bank = int(bank)
        self.bank_per_axis = bool(bank_per_axis) and self.bank > 0
        self.flow_encoder = flow_encoder
        self.imu_encoder = imu_encoder
        self.fusion = fusion(dim=dim) if callable(fusion) and not isinstance(fusion, nn.Module) else fusion
        self.prior, self.real_path, self.path_scale = prior, bool(real_path), float(path_scale)
        self.repaired_input, self.correction = bool(repaired_input), bool(correction)
        self.vision_input, self.vision_scale = bool(vision_input), float(vision_scale)
        if not correction_max_deg > 0:
            raise ValueError(f"model.correction_max_deg must be > 0, got {correction_max_deg}")
        self.correction_max = math.radians(float(correction_max_deg))
        in_dim = self.fusion.out_dim + (6 + 3 * self.bank if self.real_path else 0)
        in_dim += 2 * int(self.repaired_input) + 4 * int(self.vision_input)
        if callable(head) and not isinstance(head, nn.Module):
            kw: dict = {"extra": self.bank * (3 if self.bank_per_axis else 1)} if self.bank else {}
            if self.correction:
                kw |= {"raw": 3, "raw_max": self.correction_max}
            head = head(in_dim=in_dim, **kw)
        self.head = head

    def path_features(
        self, r: torch.Tensor, prior: torch.Tensor | None, offsets: torch.Tensor | None = None
    ) -> torch.Tensor:
        """``(B, T, 6 + 3K)``: ``log r_t``, ``log(r_t^-1 ⊗ p_t)`` and, with a bank, its K offsets ``(B, T, K, 3)``
        (:meth:`bank_offsets`) (rad), times ``path_scale``."""
        a = quat_log(r)
        b = torch.zeros_like(a) if prior is None or self.prior == "none" else quat_log(quat_mul(quat_conj(r), prior))
        parts = [a, b] if offsets is None else [a, b, offsets.flatten(-2)]
        return torch.cat(parts, dim=-1) * self.path_scale

    def bank_offsets(self, prior: torch.Tensor | None, bank: torch.Tensor | None) -> torch.Tensor:
        """``(B, T, K, 3)``: ``log(p_t^-1 ⊗ b_kt)`` (rad)."""
        if bank is None or prior is None or bank.shape[-2] != self.bank:
            raise ValueError(f"this network mixes a bank of {self.bank} classical paths: pass prior and bank")
        return quat_log(quat_mul(quat_conj(prior)[..., None, :].expand_as(bank), bank))

    def forward(
        self,
        flow: torch.Tensor,
        imu: torch.Tensor,
        r: torch.Tensor | None = None,
        prior: torch.Tensor | None = None,
        bank: torch.Tensor | None = None,
        repaired: torch.Tensor | None = None,
        vision: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Corrections ``Δ (B, T, 4)`` relative to :meth:`base` from flow ``(B, T, 2, h, w)`` and IMU
        ``(B, T, K, 6)``; with ``real_path`` also the window's real path ``r (B, T, 4)`` and ``prior (B, T, 4)``
        (both relative to the window's reference); with a bank, ``bank (B, T, K, 4)`` (same reference); with
        ``inputs.repaired``, ``repaired (B, T, 2)`` (None: no fault); with ``inputs.vision``, ``vision (B, T, 4)``
        (None: no pair measured)."""
        return self.outputs(flow, imu, r, prior, bank, repaired, vision)[0]

    def outputs(
        self,
        flow: torch.Tensor,
        imu: torch.Tensor,
        r: torch.Tensor | None = None,
        prior: torch.Tensor | None = None,
        bank: torch.Tensor | None = None,
        repaired: torch.Tensor | None = None,
        vision: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(Δ, c)``: :meth:`forward`'s ``Δ`` and the real camera's correction ``c (B, T, 4)`` (the identity
        without ``correction``)."""
        return self.decode(*self.encode(flow, imu), r, prior, bank, repaired, vision)

    def encode(self, flow: torch.Tensor, imu: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The encoders' per-step features ``(f_v, f_i)``, each ``(B, T, dim)``: every step on its own (a live
        run encodes each step once, as it arrives, and :meth:`decode` s the windows from them)."""
        return self.flow_encoder(flow), self.imu_encoder(imu)

    def decode(
        self,
        f_v: torch.Tensor,
        f_i: torch.Tensor,
        r: torch.Tensor | None = None,
        prior: torch.Tensor | None = None,
        bank: torch.Tensor | None = None,
        repaired: torch.Tensor | None = None,
        vision: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`outputs` from the encoders' features (:meth:`encode`): fusion, path inputs, head."""
        x, offsets = self.head_inputs(f_v, f_i, r, prior, bank, repaired, vision)
        return self.head_outputs(self.head(x), offsets)

    def head_inputs(
        self,
        f_v: torch.Tensor,
        f_i: torch.Tensor,
        r: torch.Tensor | None = None,
        prior: torch.Tensor | None = None,
        bank: torch.Tensor | None = None,
        repaired: torch.Tensor | None = None,
        vision: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The head's input ``(B, T, D)`` (fused features, path features, the repaired / vision channels) and the
        bank's offsets (:meth:`bank_offsets`; None without a bank)."""
        offsets = self.bank_offsets(prior, bank) if self.bank else None
        x = self.fusion(f_v, f_i)
        if self.real_path:
            if r is None:
                raise ValueError("this network takes the real path as an input (real_path=True): pass r")
            x = torch.cat([x, self.path_features(r, prior, offsets).to(x.dtype)], dim=-1)
        if self.repaired_input:
            rep = x.new_zeros(*x.shape[:-1], 2) if repaired is None else repaired.to(x.dtype)
            x = torch.cat([x, rep], dim=-1)
        if self.vision_input:
            vis = x.new_zeros(*x.shape[:-1], 4) if vision is None else vision.to(x.dtype)
            x = torch.cat([x, vis[..., :3] * self.vision_scale, vis[..., 3:]], dim=-1)
        return x, offsets

    def head_outputs(self, y: torch.Tensor, offsets: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """``(Δ, c)`` from the head's raw outputs ``y`` and the bank's offsets at the same steps."""
        if self.correction:
            c, y = quat_exp(y[..., -3:]), y[..., :-3]
        else:
            c = torch.zeros_like(y[..., :4])
            c[..., 0] = 1.0
        if offsets is None:
            return y, c
        w = y[..., 4:].unflatten(-1, (self.bank, 3)) if self.bank_per_axis else y[..., 4:, None]
        mix = (w * offsets.to(y.dtype)).sum(-2)
        return quat_mul(quat_exp(mix), y[..., :4]), c

    def base(self, r: torch.Tensor, prior: torch.Tensor | None) -> torch.Tensor:
        """The path the correction applies to: ``r`` or, with a prior, ``prior``."""
        if self.prior == "none":
            return r
        if prior is None:
            raise ValueError(f"this network predicts a residual on the {self.prior!r} prior: pass prior")
        return prior

    @staticmethod
    def virtual(r: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
        return quat_mul(r, delta)

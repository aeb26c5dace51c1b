"""The LightningModule: the fusion network, the five losses, stage-dependent optimisation, validation with
ground-truth metrics, TensorBoard figures."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import lightning as L
import torch

from fwstab.geometry.camera import CameraModel
from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul
from fwstab.losses import (
    distortion_loss,
    flow_consistency_loss,
    protrusion_loss,
    reconstruction_loss,
    smoothness_loss,
)
from fwstab.metrics.ground_truth import attenuation_db, deviation_deg, jitter_deg_s
from fwstab.models.network import StabNet
from fwstab.training.stages import LOSS_NAMES
from fwstab.warp.core import output_K


@dataclass(frozen=True)
class LossConfig:
    """Weights and parameters of the five losses (SPEC 6)."""

    weights: dict[str, float] = field(
        default_factory=lambda: {
            "smoothness": 1.0,
            "distortion": 1.0,
            "protrusion": 1.0,
            "flow_consistency": 1.0,
            "reconstruction": 0.1,
        }
    )
    lambda_c0: float = 1.0
    lambda_c1: float = 4.0
    beta0_deg: float = 6.0
    beta1: float = 100.0
    alpha: float = 0.85
    horizon: int = 10
    sigma: float = 2.5
    fb_weight: float = 1.0
    lambda_grad: float = 1.0
    scales: tuple[float, ...] = (1.0, 0.5, 0.25)
    zoom: float = 1.0  # output focal / source focal used by the warp-based losses
    # the two image-domain losses are evaluated on every k-th frame (pair) of a window: an unbiased estimate
    # of the per-frame mean at 1/k of the cost (they dominate a training step otherwise)
    reconstruction_stride: int = 8
    flow_consistency_stride: int = 4
    # "mse" (default): gt_jitter is the windows' mean squared rate, so the shakiest windows dominate it; "log":
    # the mean over windows of log(mean squared rate + gt_jitter_eps), i.e. -ln(10)/10 x the windows' mean
    # attenuation in dB up to a constant -- every window counts by its ratio, as the clip-level metric does
    gt_jitter_form: str = "mse"
    gt_jitter_eps: float = 1e-4  # (rad/s)^2, ~(0.6 deg/s)^2: below the sensing floor (log form only)
    # supervised terms (synthetic data only), each on in every stage whenever its weight is > 0
    # (default off): "gt_jitter", the mean squared rate (rad/s)^2 of the deviation of v from the windows'
    # ``q_target`` (the jitter metric's square); "gt_deviation", the mean squared deviation angle (rad^2). The
    # rate alone leaves a constant offset per window free, and overlapping windows that disagree by a constant
    # are blended at inference into a ramp (new jitter): the deviation term anchors every window to the target;
    # "gt_real" (with ``model.correction``), the mean squared rate (rad/s)^2 of the corrected real camera's
    # world-frame error ``q_true ⊗ (r ⊗ c)^-1`` (the part of the gyro's error no smoother can remove), plus the
    # squared window mean of ``log c`` times (fps / T)^2 (the rate alone leaves the correction's constant free)


GT_LOSSES = ("gt_jitter", "gt_deviation", "gt_real")


class StabModule(L.LightningModule):
    def __init__(
        self,
        net: StabNet,
        flow_camera: CameraModel,
        frame_camera: CameraModel,
        losses: LossConfig,
        hparams: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.net = net
        self.flow_camera, self.frame_camera = flow_camera, frame_camera
        self.loss_cfg = losses
        unknown = set(losses.weights) - set(LOSS_NAMES) - set(GT_LOSSES)
        if unknown:
            raise ValueError(f"unknown loss weight(s) {sorted(unknown)} (known: {LOSS_NAMES + GT_LOSSES})")
        if losses.weights.get("gt_real", 0.0) > 0 and not net.correction:
            raise ValueError("losses.weights.gt_real trains the real camera's correction: set model.correction=true")
        self.active_losses: tuple[str, ...] = LOSS_NAMES
        self.grad_clip: float | None = None
        self.save_hyperparameters(hparams or {}, logger=False)
        self._val_sample: dict[str, torch.Tensor] | None = None

    # ------------------------------------------------------------------------------------------ forward
    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Virtual orientations ``(B, T, 4)`` (relative to the window's reference, like ``r``): the network's
        correction applied to the real path, or to the prior path (``model.prior``)."""
        return self.outputs(batch)[0]

    def outputs(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor | None]:
        """``(v, c)``: :meth:`forward`'s virtual orientations and, with ``model.correction``, the real camera's
        correction ``c (B, T, 4)`` (else None)."""
        r = batch["r"][:, :-1]
        prior = batch["prior"][:, :-1] if "prior" in batch else None
        bank = batch["bank"][:, :-1] if "bank" in batch else None
        rep, vis = batch.get("repaired"), batch.get("vision")
        delta, c = self.net.outputs(batch["flow"], batch["imu"], r, prior, bank, rep, vis)
        return StabNet.virtual(self.net.base(r, prior), delta), (c if self.net.correction else None)

    @staticmethod
    def corrected_target(batch: dict[str, torch.Tensor], c: torch.Tensor | None, T: int) -> torch.Tensor:
        """The windows' ``q_target`` for the real camera ``r ⊗ c`` (``c`` None: ``r``): ``r̂ ⊗ q_true^-1 ⊗ q_int =
        r ⊗ c ⊗ r^-1 ⊗ q_target``, the virtual camera whose warp from ``r̂`` shows the intended path."""
        target = batch["q_target"][:, :T]
        if c is None:
            return target
        r = batch["r"][:, :T]
        return quat_mul(quat_mul(r, c), quat_mul(quat_conj(r), target))

    def compute_losses(
        self, batch: dict[str, torch.Tensor], v: torch.Tensor, names, corr: torch.Tensor | None = None
    ) -> dict[str, torch.Tensor]:
        """The terms ``names`` for the virtual path ``v``; ``corr``: the real camera's correction (the image and
        path terms then see the corrected real camera ``r ⊗ c``, every row of a frame corrected alike)."""
        c = self.loss_cfg
        T = v.shape[1]
        q_rows = batch["q_rows"][:, :T]
        r = batch["r"][:, :T]
        if corr is not None:
            q_rows = quat_mul(q_rows, corr[:, :, None].expand_as(q_rows))
            r = quat_mul(r, corr)
        out: dict[str, torch.Tensor] = {}
        if "smoothness" in names:
            out["smoothness"] = smoothness_loss(v, c.lambda_c0, c.lambda_c1)
        if "distortion" in names:
            out["distortion"] = distortion_loss(v, r, math.radians(c.beta0_deg), c.beta1)
        if "protrusion" in names:
            K = output_K(self.flow_camera, c.zoom, dtype=v.dtype)
            out["protrusion"] = protrusion_loss(v, q_rows, self.flow_camera, c.alpha, c.horizon, c.sigma, K_out=K)
        if "flow_consistency" in names:
            K = output_K(self.flow_camera, c.zoom, dtype=v.dtype)
            ts = torch.arange(0, T - 1, max(1, c.flow_consistency_stride))
            pairs = torch.stack([ts, ts + 1], dim=1)  # (K, 2): each pair becomes its own 2-frame sequence

            def two(x: torch.Tensor) -> torch.Tensor:
                return x[:, pairs].flatten(0, 1)

            out["flow_consistency"] = flow_consistency_loss(
                batch["flow"][:, ts].flatten(0, 1)[:, None],
                batch["flow_bwd"][:, ts].flatten(0, 1)[:, None],
                two(v),
                two(q_rows),
                self.flow_camera,
                K_out=K,
                fg_mask=batch["fg_mask"][:, ts].flatten(0, 1)[:, None],
                fb_weight=c.fb_weight,
            )
        gt_terms = [n for n in GT_LOSSES if n in names]
        if gt_terms and "q_target" in batch:
            gt = batch["has_gt"] > 0
            fps = batch["fps"].reshape(-1, 1, 1)
            target = self.corrected_target(batch, corr, T)
            e = quat_log(quat_mul(quat_conj(target), v))  # deviation from the target (rad)
            if "gt_real" in gt_terms and "q_true" in batch:
                # the corrected real camera's world-frame error E = q_true ⊗ r̂^-1, as its rate: what reaches the
                # output; plus the correction's window mean spread over the window (fps / T per rad): the rate leaves
                # a constant free, and overlapping windows that disagree by one are blended into a ramp
                err = quat_log(quat_mul(batch["q_true"][:, :T], quat_conj(r)))
                per = ((err[:, 1:] - err[:, :-1]) * fps.to(err.dtype)).pow(2).sum(-1).mean(-1)
                if corr is not None:
                    per = per + (quat_log(corr).mean(1) * fps[:, 0].to(err.dtype) / T).pow(2).sum(-1)
                out["gt_real"] = (per * gt).sum() / gt.sum().clamp_min(1)
            if "gt_jitter" in gt_terms:
                rate = (e[:, 1:] - e[:, :-1]) * fps.to(e.dtype)
                per = rate.pow(2).sum(-1).mean(-1)
                if c.gt_jitter_form == "log":
                    per = torch.log(per + c.gt_jitter_eps)
                elif c.gt_jitter_form != "mse":
                    raise ValueError(f"losses.gt_jitter_form must be mse or log, got {c.gt_jitter_form!r}")
                out["gt_jitter"] = (per * gt).sum() / gt.sum().clamp_min(1)
            if "gt_deviation" in gt_terms:
                per = e.pow(2).sum(-1).mean(-1)
                out["gt_deviation"] = (per * gt).sum() / gt.sum().clamp_min(1)
        if "reconstruction" in names:
            K = output_K(self.frame_camera, c.zoom, dtype=v.dtype)
            k = max(1, c.reconstruction_stride)
            out["reconstruction"] = reconstruction_loss(
                batch["frames"][:, ::k],
                v[:, ::k],
                q_rows[:, ::k],
                self.frame_camera,
                K_out=K,
                scales=c.scales,
                lambda_grad=c.lambda_grad,
            )
        return out

    def weighted_total(self, terms: dict[str, torch.Tensor]) -> torch.Tensor:
        w = self.loss_cfg.weights
        return sum(w.get(k, 1.0) * t for k, t in terms.items())

    def training_terms(self, active: tuple[str, ...]) -> tuple[str, ...]:
        """The terms a training step computes: the stage's ``active`` ones less those weighted 0 (not computed
        at all), plus every supervised term with a positive weight (on in every stage)."""
        w = self.loss_cfg.weights
        return (*(n for n in active if w.get(n, 1.0) != 0), *(n for n in GT_LOSSES if w.get(n, 0.0) > 0))

    # ----------------------------------------------------------------------------------------- training
    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        v, corr = self.outputs(batch)
        terms = self.compute_losses(batch, v, self.training_terms(self.active_losses), corr)
        loss = self.weighted_total(terms) if terms else v.sum() * 0.0
        self.log("loss", loss, on_step=True, on_epoch=False, prog_bar=True, logger=False, batch_size=v.shape[0])
        scalars = {f"train/{k}": t for k, t in terms.items()} | {"train/loss": loss}
        scalars["lr"] = torch.tensor(self.trainer.optimizers[0].param_groups[0]["lr"])
        self._log_step_scalars(scalars)
        return loss

    def _log_step_scalars(self, scalars: dict[str, torch.Tensor]) -> None:
        """Training scalars go to TensorBoard at ``global_step`` exactly (Lightning's logging step runs one
        ahead after a resume), every ``log_every_n_steps``."""
        exp = getattr(self.logger, "experiment", None)
        every = max(1, int(getattr(self.trainer, "log_every_n_steps", 1) or 1))
        if exp is None or not hasattr(exp, "add_scalar") or self.global_step % every or not self.trainer.is_global_zero:
            return
        for k, t in scalars.items():
            exp.add_scalar(k, float(t.detach()), self.global_step)

    def configure_gradient_clipping(self, optimizer, gradient_clip_val=None, gradient_clip_algorithm=None) -> None:
        if self.grad_clip is not None:
            self.clip_gradients(optimizer, gradient_clip_val=self.grad_clip, gradient_clip_algorithm="norm")

    def configure_optimizers(self):
        return torch.optim.Adam(self.net.parameters(), lr=1e-3)

    # --------------------------------------------------------------------------------------- validation
    def _eval_step(self, batch: dict[str, torch.Tensor], prefix: str) -> None:
        v, corr = self.outputs(batch)
        T = v.shape[1]
        terms = self.compute_losses(batch, v, LOSS_NAMES, corr)
        bs = v.shape[0]
        for k, t in terms.items():
            self.log(f"{prefix}/{k}", t, on_step=False, on_epoch=True, batch_size=bs)
        self.log(f"{prefix}/loss", self.weighted_total(terms), on_step=False, on_epoch=True, batch_size=bs)
        gt = batch["has_gt"] > 0
        if gt.any():
            # the intended path in the gyro world (``q_target``: what a perfect stabilizer would render), as the
            # clip-level ground-truth metrics compare the effective camera with it
            qi = self.corrected_target(batch, corr, T)[gt]
            j_out = jitter_deg_s(v[gt], qi, batch["fps"][gt])
            j_in = jitter_deg_s(batch["r"][gt][:, :T], batch["q_target"][gt][:, :T], batch["fps"][gt])
            n = int(gt.sum())
            self.log(f"{prefix}/jitter_deg_s", j_out.mean(), on_epoch=True, batch_size=n)
            self.log(f"{prefix}/jitter_input_deg_s", j_in.mean(), on_epoch=True, batch_size=n)
            self.log(f"{prefix}/attenuation_db", attenuation_db(j_in, j_out).mean(), on_epoch=True, batch_size=n)
            self.log(f"{prefix}/deviation_deg", deviation_deg(v[gt], qi).mean(), on_epoch=True, batch_size=n)
        if prefix == "val" and self._val_sample is None:
            self._val_sample = {k: x[:1].detach() for k, x in batch.items()} | {"v": v[:1].detach()}

    def validation_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        self._eval_step(batch, "val")

    def test_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        self._eval_step(batch, "test")

    def on_validation_epoch_start(self) -> None:
        self._val_sample = None

    def on_validation_epoch_end(self) -> None:
        if self._val_sample is None or self.trainer.sanity_checking:
            return
        from fwstab.training.figures import log_validation_figures

        log_validation_figures(self, self._val_sample)

"""TensorBoard figures at the end of each validation: the X-axis rotation trajectories (input, predicted,
intended; the paper's Figures 10–12) and a stabilized sample frame beside its input."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import torch
import torch.nn.functional as F

from fwstab.geometry.quaternion import quat_log
from fwstab.warp.core import output_K, output_to_source


def trajectory_figure(r: torch.Tensor, v: torch.Tensor, q_int: torch.Tensor | None, fps: float):
    """Rotation-vector components (deg) of input / predicted / intended paths, ``(T, 4)`` each."""
    t = torch.arange(v.shape[0]) / fps
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    for i, name in enumerate(("X (pitch)", "Y (yaw)", "Z (roll)")):
        ax = axes[i]
        ax.plot(t, torch.rad2deg(quat_log(r[: len(t)])[:, i]), label="input (real)", lw=1)
        ax.plot(t, torch.rad2deg(quat_log(v)[:, i]), label="predicted (virtual)", lw=1.5)
        if q_int is not None:
            ax.plot(t, torch.rad2deg(quat_log(q_int[: len(t)])[:, i]), "--", label="intended", lw=1)
        ax.set_ylabel(f"{name} (deg)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time in window (s)")
    fig.tight_layout()
    return fig


def stabilized_frame(frame: torch.Tensor, v: torch.Tensor, q_rows: torch.Tensor, camera, zoom: float = 1.0):
    """One frame ``(3, h, w)`` warped to the virtual camera ``v (4,)`` (bilinear, zeros outside)."""
    _, h, w = frame.shape
    K = output_K(camera, zoom, dtype=v.dtype)
    ys, xs = torch.meshgrid(torch.arange(h, dtype=v.dtype), torch.arange(w, dtype=v.dtype), indexing="ij")
    p = torch.stack([xs, ys], -1).reshape(-1, 2)
    src = output_to_source(p, K, v, q_rows, camera).reshape(h, w, 2)
    grid = torch.stack([src[..., 0] / (w - 1) * 2 - 1, src[..., 1] / (h - 1) * 2 - 1], -1)
    return F.grid_sample(frame[None], grid[None].to(frame.dtype), align_corners=True)[0]


def log_validation_figures(module, sample: dict[str, torch.Tensor]) -> None:
    logger = getattr(module, "logger", None)
    exp = getattr(logger, "experiment", None)
    if exp is None or not hasattr(exp, "add_figure"):
        return
    step = module.global_step
    fps = float(sample["fps"][0])
    v = sample["v"][0].double()
    r = sample["r"][0].double()
    q_int = sample["q_target"][0].double() if float(sample["has_gt"][0]) > 0 else None
    fig = trajectory_figure(r, v, q_int, fps)
    exp.add_figure("val/trajectory", fig, step)
    plt.close(fig)
    k = min(v.shape[0] - 1, v.shape[0] // 2)
    frame = sample["frames"][0, k].double()
    stab = stabilized_frame(frame, v[k], sample["q_rows"][0, k].double(), module.frame_camera)
    exp.add_image("val/input_vs_stabilized", torch.cat([frame, stab], dim=2).clamp(0, 1).float(), step)

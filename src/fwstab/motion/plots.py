"""Figures of the motion stage (matplotlib, Agg backend; written atomically as PNG)."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fwstab.imu.data import ImuData
from fwstab.io.atomic import atomic_file
from fwstab.motion.sync import SyncResult, gyro_rates_at


def sync_plot(
    path: str | os.PathLike[str],
    imu: ImuData,
    s_a: np.ndarray,
    s_b: np.ndarray,
    rotvec: np.ndarray,
    result: SyncResult,
    before: float = 0.0,
    title: str = "",
) -> None:
    """Gyro vs flow-derived angular rate per camera axis, before (offset ``before``) and after alignment,
    plus the coarse sync cost curve."""
    t = 0.5 * (s_a + s_b) - s_a[0]
    flow_rate = np.degrees(rotvec / (s_b - s_a)[:, None])
    fig, axes = plt.subplots(4, 2, figsize=(13, 9), gridspec_kw={"height_ratios": [1, 1, 1, 0.9]})
    for col, (off, label) in enumerate(((before, "before"), (result.offset, "after"))):
        g = np.degrees(gyro_rates_at(imu, s_a, s_b, off))
        for ax_i, name in enumerate("XYZ"):
            ax = axes[ax_i, col]
            ax.plot(t, g[:, ax_i], lw=1.0, label="gyro")
            ax.plot(t, flow_rate[:, ax_i], lw=1.0, alpha=0.8, label="from optical flow")
            ax.set_ylabel(f"ω{name.lower()} (deg/s)")
            if ax_i == 0:
                ax.set_title(f"{label}: offset {off * 1e3:+.2f} ms")
                ax.legend(loc="upper right", fontsize=8)
    ax = axes[3, 0]
    ax.plot(result.taus * 1e3, np.degrees(np.sqrt(result.costs)))
    ax.axvline(result.offset * 1e3, color="k", ls="--", lw=0.8)
    ax.set_xlabel("candidate offset (ms)")
    ax.set_ylabel("residual (deg/frame)")
    ax.set_title("sync cost")
    for col in (0, 1):
        axes[2, col].set_xlabel(f"video time - {s_a[0]:.3f} (s)")
    axes[3, 1].axis("off")
    axes[3, 1].text(
        0.0,
        0.5,
        f"offset {result.offset * 1e3:+.3f} ms (t_video = t_imu + offset)\n"
        f"confidence {result.confidence:.3f}\nresidual {result.rms_residual_deg:.4f} deg per frame pair\n"
        f"{result.n_pairs} frame pairs, orientation {result.orientation}",
        va="center",
        family="monospace",
    )
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.subplots_adjust(top=0.93)
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def clock_plot(path: str | os.PathLike[str], res, t_video: tuple[float, float], title: str = "", truth=None) -> None:
    """The IMU clock over the video (a :class:`~fwstab.motion.clock_sync.ClockSync`): each window's offset
    (ms, ``t_video = t_imu + offset``) with its standard error (outliers hollow), the fitted model along
    the video ``t_video = (first, last)`` (a gap where a positive step leaves no sample), its steps, and below
    each window's residual. ``truth``: a function IMU time -> video time (a synthetic clip's) drawn too."""
    model = res.model
    tv = np.linspace(t_video[0], t_video[1], 2000)
    ti = model.to_imu(tv)
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(11, 7), sharex=True, gridspec_kw={"height_ratios": [2.2, 1]})
    ax.plot(tv, (tv - ti) * 1e3, lw=1.2, color="k", label=f"fitted: {res.kind}")
    if truth is not None:
        tt = np.linspace(float(np.nanmin(ti)) - 1.0, float(np.nanmax(ti)) + 1.0, 20000)
        tvt = truth(tt)
        ax.plot(tvt, (tvt - tt) * 1e3, lw=0.8, ls="--", color="tab:green", label="truth")
    for inl, style in ((True, dict(fmt="o", color="tab:blue")), (False, dict(fmt="o", mfc="none", color="tab:red"))):
        w = [x for x in res.windows if (x.weight > 0) == inl and np.isfinite(x.offset)]
        if w:
            ax.errorbar(
                [x.t_video for x in w],
                [x.offset * 1e3 for x in w],
                yerr=[2 * x.sigma * 1e3 for x in w],
                capsize=3,
                label="windows (±2σ)" if inl else "outlier windows",
                **style,
            )
            ax2.errorbar(
                [x.t_video for x in w],
                [x.residual * 1e3 for x in w],
                yerr=[2 * x.sigma * 1e3 for x in w],
                capsize=3,
                **style,
            )
    for st in res.steps:
        for a in (ax, ax2):
            a.axvline(st.t_video, color="tab:orange", lw=0.8, ls=":")
    ax.set_ylabel("offset (ms)")
    ax.legend(fontsize=8, loc="best")
    ax.set_title(f"{len(res.windows)} windows, confidence {res.confidence:.2f}")
    ax2.axhline(0.0, color="k", lw=0.6)
    ax2.set_ylabel("residual (ms)")
    ax2.set_xlabel("video time (s)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)

"""The benchmark's figures, after the paper's: per-category scores (Figure 6), side-by-side frames
(Figures 7-8), the IMU in time and frequency (Figure 9), X-axis rotation trajectories of the input and the
network variants (Figures 10-11) and the multi-stage ablation (Figure 12).

Each function builds a matplotlib ``Figure`` (object API: no pyplot state, no backend switch) and returns it;
:func:`save` writes one as PNG atomically. Angles are the rotation vector of ``q_ref^-1 q_t`` (camera axes of
the first real frame, :func:`fwstab.smoothing.plots.path_angles`): "X axis" is the camera's x (pitch in the
camera frame; the paper's dominant flapping axis).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fwstab.geometry.rotations import sign_continuous
from fwstab.io.atomic import atomic_file
from fwstab.smoothing.plots import path_angles

PAPER_METRICS = (("stability", "stability"), ("distortion", "distortion"), ("cropping", "crop"))


def save(fig, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path, overwrite=True) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return path


def category_chart(agg: dict[str, Any], methods: Sequence[str] | None = None):
    """Grouped bars: per category (x) one bar per method, one panel per paper metric."""
    from matplotlib.figure import Figure

    cats = list(agg["categories"])
    methods = [m for m in (methods or agg["methods"]) if any(agg["categories"][c].get(m) for c in cats)]
    fig = Figure(figsize=(max(8, 1.6 * len(cats) * max(1, len(methods)) / 4), 9))
    axes = fig.subplots(len(PAPER_METRICS), 1, sharex=True)
    width = 0.8 / max(1, len(methods))
    x = np.arange(len(cats))
    cmap = _colors(len(methods))
    for ax, (key, label) in zip(axes, PAPER_METRICS, strict=True):
        for i, m in enumerate(methods):
            vals = [agg["categories"][c].get(m, {}).get(key) for c in cats]
            v = np.array([np.nan if a is None else a for a in vals], dtype=float)
            ax.bar(x + (i - (len(methods) - 1) / 2) * width, v, width, label=m, color=cmap[i])
        ax.set_ylabel(label)
        ax.set_ylim(0, 1.05)
        ax.grid(axis="y", alpha=0.3)
    axes[-1].set_xticks(x, cats)
    axes[0].legend(ncol=min(4, len(methods)), fontsize=7, loc="lower left")
    fig.suptitle("per-category scores (the paper's Figure 6)")
    fig.tight_layout()
    return fig


def _colors(n: int) -> list:
    from matplotlib import colormaps

    cmap = colormaps["tab20" if n > 10 else "tab10"]
    return [cmap(i % cmap.N) for i in range(n)]


def trajectory_figure(
    t: np.ndarray,
    q_real: np.ndarray,
    paths: dict[str, np.ndarray],
    axis: int = 0,
    q_intended: np.ndarray | None = None,
    title: str = "",
):
    """One axis (0 = x) of the real, each virtual (``paths``: label -> ``(N, 4)``) and the intended path,
    relative to the first real frame, in degrees; below, each path's deviation from the intended (or the
    real) one."""
    from matplotlib.figure import Figure

    q_real = sign_continuous(np.asarray(q_real, float))
    ref = q_real[0]
    fig = Figure(figsize=(11, 6.5))
    top, bot = fig.subplots(2, 1, sharex=True, height_ratios=[2, 1])

    def angle(q: np.ndarray) -> np.ndarray:
        return path_angles(ref, sign_continuous(np.asarray(q, float)))[:, axis]

    a_real = angle(q_real)
    a_int = None if q_intended is None else angle(q_intended)
    top.plot(t, a_real, color="0.55", lw=0.9, label="input (real)")
    if a_int is not None:
        top.plot(t, a_int, color="k", lw=1.0, ls="--", label="intended")
    for (label, q), c in zip(paths.items(), _colors(len(paths)), strict=True):
        a_v = angle(q)
        top.plot(t, a_v, lw=1.3, label=label, color=c)
        if a_int is not None:
            bot.plot(t, a_v - a_int, lw=1.0, color=c, label=label)
    if a_int is None:
        bot.plot(t, a_real - a_real.mean(), color="0.55")
        bot.set_ylabel("real - mean (deg)")
    else:
        bot.plot(t, a_real - a_int, color="0.55", lw=0.8, label="input")
        bot.set_ylabel("minus intended (deg)")
    top.set_ylabel(f"{'xyz'[axis]}-axis rotation (deg)")
    bot.set_xlabel("time (s)")
    for a in (top, bot):
        a.grid(alpha=0.3)
    top.legend(fontsize=8, loc="upper right", ncol=2)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def stages_figure(
    t: np.ndarray,
    q_real: np.ndarray,
    multi: np.ndarray | None,
    single: np.ndarray | None,
    rows: dict[str, dict[str, Any]],
    q_intended: np.ndarray | None = None,
    title: str = "multi-stage vs single-stage training (the paper's Figure 12)",
):
    """X-axis trajectories of the multi-stage (full) and single-stage models, and their scores."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 5))
    a, b = fig.subplots(1, 2, width_ratios=[2.2, 1])
    q_real = sign_continuous(np.asarray(q_real, float))
    ref = q_real[0]
    a.plot(t, path_angles(ref, q_real)[:, 0], color="0.6", lw=0.8, label="input")
    if q_intended is not None:
        a.plot(t, path_angles(ref, sign_continuous(q_intended))[:, 0], "k--", lw=1.0, label="intended")
    for label, q, c in (("multi-stage", multi, "tab:blue"), ("single stage", single, "tab:orange")):
        if q is not None:
            a.plot(t, path_angles(ref, sign_continuous(np.asarray(q, float)))[:, 0], color=c, lw=1.3, label=label)
    a.set_xlabel("time (s)")
    a.set_ylabel("x-axis rotation (deg)")
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
    keys = [k for k, _ in PAPER_METRICS]
    x = np.arange(len(keys))
    for i, (label, row) in enumerate(rows.items()):
        v = [np.nan if row.get(k) is None else row[k] for k in keys]
        b.bar(x + (i - 0.5) * 0.38, v, 0.38, label=label)
    b.set_xticks(x, [lab for _, lab in PAPER_METRICS])
    b.set_ylim(0, 1.05)
    b.grid(axis="y", alpha=0.3)
    b.legend(fontsize=8, loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def imu_figure(t: np.ndarray, gyro: np.ndarray, seconds: float = 3.0, title: str = ""):
    """Gyro rates (deg/s) over the first ``seconds`` and the amplitude spectrum of the whole log, with the
    strongest peak above 1 Hz marked (the wing-beat frequency on a flapping-wing flight)."""
    from matplotlib.figure import Figure

    t = np.asarray(t, float)
    g = np.degrees(np.asarray(gyro, float))
    fig = Figure(figsize=(11, 6.5))
    a, b = fig.subplots(2, 1)
    sel = t <= t[0] + seconds
    for k, c in zip(range(3), ("tab:red", "tab:green", "tab:blue"), strict=True):
        a.plot(t[sel] - t[0], g[sel, k], color=c, lw=0.9, label="xyz"[k])
    a.set_xlabel("time (s)")
    a.set_ylabel("angular rate (deg/s)")
    a.grid(alpha=0.3)
    a.legend(fontsize=8, loc="upper right")
    dt = float(np.median(np.diff(t)))
    n = len(t)
    win = np.hanning(n)
    f = np.fft.rfftfreq(n, dt)
    peak_f = None
    for k, c in zip(range(3), ("tab:red", "tab:green", "tab:blue"), strict=True):
        spec = np.abs(np.fft.rfft((g[:, k] - g[:, k].mean()) * win)) * 2 / win.sum()
        b.semilogy(f, spec + 1e-6, color=c, lw=0.9, label="xyz"[k])
        band = f > 1.0
        if band.any() and k == 0:
            peak_f = float(f[band][np.argmax(spec[band])])
    if peak_f is not None:
        b.axvline(peak_f, color="k", ls=":", lw=0.9)
        b.text(peak_f, b.get_ylim()[1], f" {peak_f:.1f} Hz", va="top", fontsize=8)
    b.set_xlim(0, min(60.0, f[-1]))
    b.set_xlabel("frequency (Hz)")
    b.set_ylabel("amplitude (deg/s)")
    b.grid(alpha=0.3, which="both")
    fig.suptitle(title or "IMU: time domain and spectrum (the paper's Figure 9)")
    fig.tight_layout()
    return fig


def read_frames(video: str | os.PathLike[str], indices: Sequence[int], width: int = 320) -> dict[int, np.ndarray]:
    """Frames ``indices`` of ``video`` as RGB, ``width`` px wide (decoded in one streaming pass)."""
    import cv2

    from fwstab.io.video import iter_frames

    want = sorted(set(int(i) for i in indices))
    out: dict[int, np.ndarray] = {}
    if not want:
        return out
    for i, _, img in iter_frames(video, "rgb24", 0, want[-1] + 1):
        if i in want:
            h = max(2, round(img.shape[0] * width / img.shape[1]))
            out[i] = cv2.resize(img, (width, h), interpolation=cv2.INTER_AREA)
    return out


def frames_figure(videos: dict[str, str | os.PathLike[str]], indices: Sequence[int], width: int = 320, title: str = ""):
    """A grid: one row per video (label -> path), one column per frame index (the paper's Figures 7-8)."""
    from matplotlib.figure import Figure

    grid = {label: read_frames(v, indices, width) for label, v in videos.items()}
    nr, nc = len(videos), len(indices)
    fig = Figure(figsize=(2.6 * nc + 1.4, 1.6 * nr + 0.6))
    axes = np.atleast_2d(fig.subplots(nr, nc, squeeze=False))
    for r, (label, frames) in enumerate(grid.items()):
        for c, i in enumerate(indices):
            ax = axes[r, c]
            if i in frames:
                ax.imshow(frames[i])
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"frame {i}", fontsize=8)
            if c == 0:
                ax.set_ylabel(label, fontsize=8)
    fig.suptitle(title or "input and stabilized frames (the paper's Figures 7-8)")
    fig.tight_layout()
    return fig

"""Camera-path plot: real, virtual (and intended) orientation per axis, as a PNG.

Angles are the **rotation-vector components, in degrees, of each orientation relative to the first real
frame**, expressed in that first frame's camera axes: ``r_k = log(q_real_0^-1 ⊗ q_k)``, panels x (pitch: the
optical axis tilting), y (yaw: panning), z (roll about the optical axis). For moderate angles these are the
usual pitch / yaw / roll; they are exact for a rotation about one axis and lose meaning beyond 180° (the
vector wraps). Every curve uses the same reference, so the gap between curves is the correction. A fourth
panel shows the angle between the virtual and the real camera (the correction the warp applies) and, when
given, between each of them and the intended path.
"""

from __future__ import annotations

import os

import numpy as np

from fwstab.geometry.rotations import qangle_between, qconj, qlog, qmul, sign_continuous
from fwstab.io.atomic import atomic_file


def path_angles(q_ref: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``(N, 3)`` degrees: rotation vector of ``q_ref^-1 ⊗ q_k`` (camera axes of ``q_ref``)."""
    return np.degrees(qlog(qmul(qconj(np.asarray(q_ref, float))[None], np.asarray(q, float))))


def path_plot(
    path_png: str | os.PathLike[str],
    t: np.ndarray,
    q_real: np.ndarray,
    q_virtual: np.ndarray,
    q_intended: np.ndarray | None = None,
    title: str | None = None,
    marked: tuple[tuple[float, float], ...] = (),
) -> None:
    """Write the path plot (see the module docstring) to ``path_png`` atomically; ``marked``: spans
    ``(t0, t1)`` (s, the plot's clock) shaded on every axis, labelled as the gyro repaired from the video."""
    from matplotlib.figure import Figure  # object API: no pyplot, no global backend switch

    t = np.asarray(t, dtype=np.float64)
    q_real = sign_continuous(np.asarray(q_real, dtype=np.float64))
    q_virtual = sign_continuous(np.asarray(q_virtual, dtype=np.float64))
    ref = q_real[0]
    curves = [("real", q_real, "tab:gray", 0.9), ("virtual", q_virtual, "tab:blue", 1.4)]
    if q_intended is not None:
        qi = sign_continuous(np.asarray(q_intended, dtype=np.float64))
        curves.append(("intended", qi, "tab:green", 1.0))
    fig = Figure(figsize=(10, 9), dpi=100)
    axes = fig.subplots(4, 1, sharex=True)
    labels = ("x / pitch (deg)", "y / yaw (deg)", "z / roll (deg)")
    angles = {name: path_angles(ref, q) for name, q, _, _ in curves}
    for i, ax in enumerate(axes[:3]):
        for name, _, color, lw in curves:
            ax.plot(t, angles[name][:, i], color=color, lw=lw, label=name)
        ax.set_ylabel(labels[i])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    ax = axes[3]
    ax.plot(t, np.degrees(qangle_between(q_virtual, q_real)), color="tab:blue", label="virtual vs real")
    if q_intended is not None:
        qi = curves[2][1]
        ax.plot(t, np.degrees(qangle_between(q_real, qi)), color="tab:gray", label="real vs intended")
        ax.plot(t, np.degrees(qangle_between(q_virtual, qi)), color="tab:green", label="virtual vs intended")
    for i, (a, b) in enumerate(marked):
        for k, axk in enumerate(axes):
            axk.axvspan(
                a, b, color="tab:orange", alpha=0.2, lw=0, label="gyro repaired from video" if i == k == 0 else None
            )
    if marked:
        axes[0].legend(loc="upper right", fontsize=8)
    ax.set_ylabel("angle (deg)")
    ax.set_xlabel("video time (s)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(title or "camera path (relative to the first real frame, camera axes)")
    # fixed margins (tight_layout measured every tick label: a quarter of the plot's time)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.06, top=0.94, hspace=0.12)
    with atomic_file(path_png) as tmp:
        fig.savefig(tmp, format="png")

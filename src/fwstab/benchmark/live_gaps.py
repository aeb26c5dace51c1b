"""``fwstab benchmark live-gaps``: ``fwstab live``'s real camera across a gap of the IMU log, against the truth.

Examples::

    fwstab benchmark live-gaps data=data/val-faults-none split=val
    fwstab benchmark live-gaps data=data/synth-faults-none split=test gap_at=2.0

Per synthetic clip (``data`` / ``split`` or ``clips``): the live loop (:func:`fwstab.live.run.run_live`, the
causal path) replays the clip, not paced (the log in the IMU buffer before the first frame: no reader thread to
lag), with its true IMU offset and the log less ``gap_s`` seconds from ``gap_at`` (video clock, after the first
frame), once per row of ``rows`` (a name and ``fwstab live`` options: ``imu_bridge``, ``bridge.*``), and once
with the whole log. Per row, the mean over the clips of: the real camera's angle to the truth
(``gt/trajectory.npz``, both aligned at the last frame before the gap) over the ``after_frames`` frames after it
(``after``) and its largest inside it (``inside``); ``after`` against the run with the whole log instead (``vs
gyro``: the bridge's own error, without the gyro's drift over the same frames); the frames bridged and held; the
bridge's CPU per bridged frame (its thread's time). Reference row ``the gyro (no gap)``: the whole log's run
against the truth over the same frames.

JSON ``{"settings", "rows": [{"name", "clips": [...], means...}]}`` (``out=``, else
``benchmark_live_gaps.json`` in the run's folder).
"""

from __future__ import annotations

import logging
import os
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import hydra_app
from fwstab.benchmark.pathlevel import print_table, select_clips, write_results
from fwstab.config import to_dataclass
from fwstab.data.clip import Clip
from fwstab.errors import InputError
from fwstab.geometry.rotations import qconj, qmul
from fwstab.imu.integrate import OrientationTrack
from fwstab.live.bridge import BridgeOptions
from fwstab.live.feed import replay_feed
from fwstab.live.run import LiveOptions, LiveResult, causal_stream, run_live

log = logging.getLogger(__name__)
FIGURES = ("after_deg", "inside_deg", "vs_gyro_deg", "bridged", "held", "cpu_ms")


def _deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0, 1)))


def _mean(values: list[float]) -> float:
    """The mean of the finite ``values`` (NaN when none is)."""
    v = np.asarray(values, float)
    return float(v[np.isfinite(v)].mean()) if np.isfinite(v).any() else float("nan")


def row_options(row: dict[str, Any]) -> LiveOptions:
    """A row's live options: ``imu_bridge`` and ``bridge.*`` over the defaults (no status line)."""
    known = {"name", "imu_bridge", "bridge"}
    if "name" not in row or set(row) - known:
        raise InputError(None, f"a row is {{name, imu_bridge, bridge}}, got {sorted(row)}")
    bridge = to_dataclass(BridgeOptions, dict(row.get("bridge") or {}), "rows.bridge")
    return replace(LiveOptions(status=False), imu_bridge=bool(row.get("imu_bridge", True)), bridge=bridge)


def replay(clip: Clip, gap: tuple[float, float] | None, opts: LiveOptions, out: Path) -> LiveResult:
    """``clip`` through the live loop with its true offset, its log less ``gap`` (IMU clock)."""
    imu, off = clip.imu(), float(clip.gt().time_offset)
    keep = np.ones(len(imu.t), bool) if gap is None else (imu.t < gap[0]) | (imu.t > gap[1])
    feed = replay_feed(str(clip.dir), None, time_offset=off)
    for t, g in zip(imu.t[keep], imu.gyro[keep], strict=True):  # all in the buffer first: no reader to lag
        feed.buffer.add(t, g)
    feed.buffer.close()
    feed.readers = []
    return run_live(feed, causal_stream(0.25, 3), str(out), replace(opts, overwrite=True, path_file=False))


def gap_figures(clip: Clip, gap: tuple[float, float], res: LiveResult, whole: LiveResult, n_after: int) -> dict:
    """The figures of one run (module docstring); ``gap`` on the IMU clock."""
    gt, ro = clip.gt(), float(clip.meta.readout)
    t_imu = res.t - float(gt.time_offset)  # the mid rows
    qt = OrientationTrack(gt.t, gt.q_true).at(res.t)
    before = np.flatnonzero(t_imu + ro / 2 < gap[0])
    after = np.flatnonzero(t_imu - ro / 2 > gap[1])[:n_after]
    inside = (t_imu > gap[0]) & (t_imu < gap[1])
    if not len(before) or not len(after) or not inside.any():
        raise InputError(clip.dir, f"the gap {gap[0]:.2f}..{gap[1]:.2f} s (IMU clock) leaves no frame before or after")
    k0 = int(before[-1])
    rel = lambda q: qmul(qconj(q[k0])[None], q)  # noqa: E731
    e, e_gyro = _deg(rel(res.q_real), rel(qt)), _deg(rel(res.q_real), rel(whole.q_real))
    s = res.summary()
    return {
        "clip": clip.id,
        "after_deg": float(e[after].mean()),
        "inside_deg": float(e[inside].max()),
        "vs_gyro_deg": float(e_gyro[after].mean()),
        "bridged": int(res.bridged),
        "held": int(res.held),
        "cpu_ms": float(s["bridge_cpu_ms_per_frame"]) if res.bridged else float("nan"),
        "gyro_after_deg": float(_deg(rel(whole.q_real), rel(qt))[after].mean()),
    }


def benchmark_live_gaps(cfg: DictConfig) -> dict[str, Any]:
    """The rows on every clip (module docstring)."""
    rows = OmegaConf.to_container(cfg.rows, resolve=True) if cfg.rows else []
    opts = [row_options(r) for r in rows]
    if not rows:
        raise InputError(None, "rows=[...] is empty")
    if float(cfg.gap_s) <= 0 or float(cfg.gap_at) <= 0:
        raise InputError(None, f"gap_at and gap_s must be > 0, got {cfg.gap_at}, {cfg.gap_s}")
    clips = select_clips(cfg)
    per: list[list[dict]] = [[] for _ in rows]
    gyro = []
    with tempfile.TemporaryDirectory(prefix="fwstab-gaps-") as tmp:
        out = Path(tmp) / "live.mp4"
        for clip in clips:
            t0 = float(clip.frame_times().t_start[0]) - float(clip.gt().time_offset)
            gap = (t0 + float(cfg.gap_at), t0 + float(cfg.gap_at) + float(cfg.gap_s))
            whole = replay(clip, None, LiveOptions(status=False), out)
            for i, (row, o) in enumerate(zip(rows, opts, strict=True)):
                f = gap_figures(clip, gap, replay(clip, gap, o, out), whole, int(cfg.after_frames))
                per[i].append(f)
                log.info(f"{clip.id} / {row['name']}: {f['after_deg']:.3f} deg after the gap, {f['bridged']} bridged")
            gyro.append(per[0][-1]["gyro_after_deg"])
    result_rows = []
    for row, got in zip(rows, per, strict=True):
        means = {k: _mean([g[k] for g in got]) for k in FIGURES}
        result_rows.append({"name": row["name"], **means, "after_max_deg": max(g["after_deg"] for g in got)})
        result_rows[-1]["clips"] = got
    header = ["row", "after deg", "after max", "inside deg", "vs gyro deg", "bridged", "held", "CPU ms/frame"]
    body = [[r["name"], r["after_deg"], r["after_max_deg"], *(r[k] for k in FIGURES[1:])] for r in result_rows]
    body.append(["the gyro (no gap)", float(np.mean(gyro)), float(np.max(gyro)), None, 0.0, None, None, None])
    load = os.getloadavg()[0]
    title = (
        f"live real camera across a {float(cfg.gap_s):g} s IMU gap at {float(cfg.gap_at):g} s, {len(clips)} clips "
        f"(means; load average {load:.1f})"
    )
    print_table(title, header, body, digits=3)
    settings = {k: cfg[k] for k in ("gap_at", "gap_s", "after_frames")} | {"clips": [c.id for c in clips]}
    result = {"settings": settings, "rows": result_rows, "gyro_after_deg": float(np.mean(gyro)), "load": load}
    write_results(cfg, "benchmark_live_gaps", result)
    return result


main = hydra_app("benchmark_live_gaps")(benchmark_live_gaps)

if __name__ == "__main__":
    main()

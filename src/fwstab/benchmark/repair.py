"""The gyro repair against the ground truth of faulted synthetic clips: ``fwstab benchmark repair
'data=[<dataset>, ...]' [out=table.md] [width=640] [bias=true always=true]`` (datasets from ``fwstab synthesize
plan=benchmark synth/faults=<family>``; ``detail_width=640``: the pairs over gaps and bursts at 640 px;
``gap_prior_scale=<x>``: the prior's looseness over a gap; ``spanning=false``: no flow across each gap;
``anchored=false``: the flows across each piece only, not from its anchor frames to every frame inside;
``span_frames``, ``span_width``, ``anchor_max_deg``, ``anchor_sigma_scale``: those flows' reach, width, turn limit
and weight; ``wingbeat=false``, ``wingbeat_prior_scale``, ``burst_join_s``: a burst's wing-beat prior and how
close bursts are joined; ``wingbeat_gaps=false``, ``wingbeat_gap_prior_scale``, ``wingbeat_gap_min_sigma_deg``:
the wing-beat prior over a gap; ``scale_vision=false``, ``vision_scale_trim``, ``vision_scale_power``: the flow's
sigmas scaled by its error on the calibration pairs or not, that scale's trim and power; ``gap_beat_cv=false``,
``gap_beat_cv_scales``, ``gap_beat_cv_sep_s``: the gap beat's scale chosen on held-out gyro or not, the scales tried,
the held-out stretches' distance from the gap,
:class:`~fwstab.motion.repair.RepairConfig`). The table's repair time is CPU seconds (``time.process_time``) per clip.

Per clip, the IMU is put on the video clock by the clip's *true* time map (``gt/faults.npz``; the constant
offset of ``gt/trajectory.npz`` for a clean clip), so the sync's error is not measured; a negative clock step's
remeasured samples are dropped (the first reading of each instant is kept). Three real camera paths at the
frames' mid rows: the raw gyro, the repaired gyro (:func:`fwstab.motion.repair_source.repair_source`), and the
flow-only path (the ``flow_only`` method's chained flow rotations). Scores against ``q_true``:

- ``rate``: RMS over frame pairs of the error of the per-frame rotation rate ``log(q_k^-1 q_{k+1}) / Δt``
  (deg/s);
- ``span``: per repaired span, the largest orientation error over it measured from the frame before it
  (``angle((q_a^-1 q_k)^-1 (q_true,a^-1 q_true,k))`` for the span's frames ``k``; deg; the report's spans);
  the table gives their maximum and median over the family;
- ``att``: the ground-truth attenuation (dB) of ``gyroflow_default`` planned on that path
  (:func:`fwstab.metrics.evaluate.ground_truth_metrics`, the warp's effective camera, no rendering).

Clips with vibration bursts or dropouts (``gt/faults.yaml``) also get the rate error and the attenuation over the
frame pairs that touch a true burst or dropout and over the others (a second table: where a family's loss sits).
"""

from __future__ import annotations

import functools
import logging
import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.data.source import load_source
from fwstab.errors import InputError
from fwstab.geometry.rolling_shutter import mid_row_time
from fwstab.geometry.rotations import qangle, qconj, qlog, qmul
from fwstab.imu.data import ImuData
from fwstab.imu.integrate import OrientationTrack
from fwstab.io.atomic import write_text_atomic
from fwstab.methods.flow_only import FlowOnly
from fwstab.metrics.evaluate import ground_truth_metrics
from fwstab.motion.repair import RepairConfig
from fwstab.motion.repair_source import measure_pair_rotations, repair_source
from fwstab.motion.repair_vision import measure_spanning_rotations
from fwstab.smoothing.flow_only import integrate_rotations
from fwstab.smoothing.gyroflow_default import GyroflowDefault
from fwstab.synth.faults import read_fault_truth

log = logging.getLogger(__name__)


def true_clock_source(clip_dir: Path):
    """The clip's Source with its IMU on the video clock by the true time map (module docstring)."""
    src = load_source(clip_dir)
    truth = read_fault_truth(clip_dir)
    gt = src.clip.gt()
    if truth is None:
        return replace(src, time_offset=float(gt.time_offset))
    tmap = truth.time_map
    tv = tmap(src.imu.t)
    keep = tv > np.maximum.accumulate(np.r_[-np.inf, tv[:-1]])
    off = float(tmap.offset)
    imu = ImuData(tv[keep] - off, src.imu.gyro[keep], None if src.imu.accel is None else src.imu.accel[keep])
    clip = src.clip.with_imu(imu)
    return replace(src, imu=imu, time_offset=off, clip=clip)


def _path(src, frame_t: np.ndarray) -> np.ndarray:
    off = src.time_offset
    imu = src.imu.padded_to(float(frame_t[0]) - off - 0.01, float(frame_t[-1]) - off + 0.01)
    return OrientationTrack.from_imu(imu, off).at(frame_t)


def _rate_err(t: np.ndarray, q: np.ndarray, q_true: np.ndarray, pairs: np.ndarray | None = None) -> float:
    dt = np.diff(t)[:, None]
    e = qlog(qmul(qconj(q[:-1]), q[1:])) / dt - qlog(qmul(qconj(q_true[:-1]), q_true[1:])) / dt
    e2 = (e**2).sum(axis=1)
    return math.degrees(math.sqrt(float(np.mean(e2 if pairs is None else e2[pairs]))))


def _span_errs(q: np.ndarray, q_true: np.ndarray, spans) -> list[float]:
    out = []
    for a, b in spans:
        rel = qmul(qconj(q[a])[None], q[a : b + 1])
        rel_t = qmul(qconj(q_true[a])[None], q_true[a : b + 1])
        out.append(math.degrees(float(qangle(qmul(qconj(rel), rel_t)).max())))
    return out


def score_clip(
    clip_dir: Path,
    config: RepairConfig | None = None,
    always: bool = False,
    width: int = 320,
    detail_width: int = 0,
    spanning: bool = True,
    anchored: bool = True,
    span_frames: int = 10,
    span_width: int = 0,
    anchor_max_deg: float | None = None,
    anchor_sigma_scale: float = 1.0,
) -> dict[str, Any]:
    src = true_clock_source(clip_dir)
    clip = src.clip
    H, ro = src.camera.height, src.readout
    frame_t = mid_row_time(src.t_start, H, ro)
    q_true = clip.gt().true_track().at(frame_t, extrapolate=True)
    t0, c0 = time.perf_counter(), time.process_time()
    measure = functools.partial(measure_pair_rotations, width=width)
    detail = functools.partial(measure_pair_rotations, width=detail_width) if detail_width > 0 else None
    fixed, report = repair_source(
        src,
        config=config,
        always=always,
        measure=measure,
        measure_detail=detail,
        measure_spanning=functools.partial(measure_spanning_rotations, width=span_width or width) if spanning else None,
        anchored=anchored,
        span_frames=span_frames,
        anchor_max_deg=anchor_max_deg,
        anchor_sigma_scale=anchor_sigma_scale,
    )
    took, cpu = time.perf_counter() - t0, time.process_time() - c0
    rv, _ = FlowOnly.rotations_from_clip(clip)
    rv = np.where(np.isfinite(rv), rv, 0.0)
    paths = {"raw": _path(src, frame_t), "repaired": _path(fixed, frame_t), "flow_only": integrate_rotations(rv)}
    spans = [s.frames for s in report.spans if s.frames is not None]
    smoother = GyroflowDefault()
    out: dict[str, Any] = {
        "clip": clip.id,
        "identical": fixed is src,
        "spans": len(report.spans),
        "unrepaired": len(report.unrepaired),
        "pairs": report.pairs_used,
        "seconds": took,
        "cpu_seconds": cpu,
        "bias_deg_s": np.degrees(report.bias).round(3).tolist() if report.bias.size else None,
        "vision_scale": round(report.vision_scale, 3),
        "gap_beat_scale": report.gap_beat_scale,
        "gap_beat_departed": report.gap_beat_departed,
    }
    inside = _burst_pairs(clip_dir, frame_t)
    q_int = clip.gt().intended_track().at(frame_t, extrapolate=True)
    for name, q in paths.items():
        qv = smoother.smooth(frame_t, q)
        g = ground_truth_metrics(clip, {"t": frame_t, "q_virtual": qv, "q_real": q})
        errs = _span_errs(q, q_true, spans)
        out[name] = {
            "rate": _rate_err(frame_t, q, q_true),
            "span": max(errs) if errs else math.nan,
            "spans": errs,
            "att": float(g["attenuation_db"]),
        }
        if inside.any():
            e = qmul(qmul(q_true, qconj(q)), qv)  # the effective virtual camera (ground_truth_metrics)
            for part, m in (("in", inside), ("out", ~inside)):
                ji, jo = _jitter(q_true, q_int, frame_t, m), _jitter(e, q_int, frame_t, m)
                out[name][f"att_{part}"] = 20.0 * math.log10(ji / max(jo, 1e-12))
                out[name][f"rate_{part}"] = _rate_err(frame_t, q, q_true, m)
    return out


def _burst_pairs(clip_dir: Path, frame_t: np.ndarray) -> np.ndarray:
    """``(N - 1,)`` bool: the frame pairs that touch one of the clip's true vibration bursts or dropouts
    (gt/faults.yaml)."""
    out = np.zeros(len(frame_t) - 1, bool)
    f = clip_dir / "gt" / "faults.yaml"
    events = (yaml.safe_load(f.read_text()) or {}).get("imu") or {} if f.exists() else {}
    for b in (events.get("vibration") or []) + (events.get("dropouts") or []):
        out |= (frame_t[1:] >= float(b["t0"])) & (frame_t[:-1] <= float(b["t1"]))
    return out


def _jitter(q: np.ndarray, q_int: np.ndarray, t: np.ndarray, pairs: np.ndarray) -> float:
    """The jitter (deg/s RMS of the deviation's frame-to-frame rate, :func:`fwstab.metrics.ground_truth.
    jitter_deg_s`) over the frame pairs ``pairs``."""
    e = qlog(qmul(qconj(q_int), q))
    r = np.diff(e, axis=0) / float(np.median(np.diff(t)))
    return math.degrees(math.sqrt(float((r[pairs] ** 2).sum(axis=1).mean())))


def family_table(rows: dict[str, list[dict[str, Any]]]) -> str:
    head = (
        "| family | clips | spans (unrepaired) | rate err deg/s raw / repaired / flow | span err deg, max (median): "
        "raw / repaired / flow | gyroflow_default att dB raw / repaired / flow | repair CPU s/clip |"
    )
    lines = [head, "|" + "---|" * 7]
    for fam, rs in rows.items():

        def m(path: str, key: str, rs=rs) -> float:
            v = [r[path][key] for r in rs if math.isfinite(r[path][key])]
            return float(np.mean(v)) if v else math.nan

        def mx(path: str, rs=rs) -> str:
            v = [e for r in rs for e in r[path]["spans"]]
            return f"{np.max(v):.2f} ({np.median(v):.2f})" if v else "–"

        sp = sum(r["spans"] for r in rs)
        un = sum(r["unrepaired"] for r in rs)
        lines.append(
            f"| {fam} | {len(rs)} | {sp} ({un}) | {m('raw', 'rate'):.3f} / {m('repaired', 'rate'):.3f} / "
            f"{m('flow_only', 'rate'):.3f} | {mx('raw')} / {mx('repaired')} / {mx('flow_only')} | "
            f"{m('raw', 'att'):.2f} / {m('repaired', 'att'):.2f} / {m('flow_only', 'att'):.2f} | "
            f"{np.mean([r['cpu_seconds'] for r in rs]):.2f} |"
        )
    burst = {fam: rs for fam, rs in rows.items() if any("att_in" in r["repaired"] for r in rs)}
    if burst:
        lines += [
            "",
            "| family | rate err deg/s in bursts and dropouts (outside): raw / repaired | gyroflow_default att dB "
            "in bursts and dropouts (outside): raw / repaired |",
            "|---|---|---|",
        ]
    for fam, rs in burst.items():

        def b(path: str, key: str, rs=rs) -> str:
            v = [r[path] for r in rs if f"{key}_in" in r[path]]
            if key == "rate":
                return " (".join(f"{math.sqrt(np.mean([x[f'rate_{p}'] ** 2 for x in v])):.3f}" for p in ("in", "out"))
            return " (".join(f"{np.mean([x[f'att_{p}'] for x in v]):.2f}" for p in ("in", "out"))

        lines.append(
            f"| {fam} | {b('raw', 'rate')}) / {b('repaired', 'rate')}) | {b('raw', 'att')}) / {b('repaired', 'att')}) |"
        )
    return "\n".join(lines)


def benchmark_repair(cfg: DictConfig) -> str:
    """The per-family table of ``cfg.data`` (see ``conf/benchmark_repair.yaml``); printed, written to ``cfg.out``."""
    data = [Path(str(d)) for d in (cfg.data or [])]
    if not data:
        raise InputError(None, "data=[<dataset>, ...] is required (fwstab synthesize plan=benchmark synth/faults=...)")
    rcfg = RepairConfig(bias=bool(cfg.bias), misalignment=bool(cfg.misalignment))
    if cfg.gap_prior_scale is not None:
        rcfg = replace(rcfg, gap_prior_scale=float(cfg.gap_prior_scale))
    floats = (
        *("wingbeat_prior_scale", "burst_join_s", "wingbeat_gap_prior_scale", "wingbeat_gap_min_sigma_deg"),
        *("wingbeat_gap_context_s", "wingbeat_clip_prior_scale", "vision_scale_trim", "vision_scale_power"),
        *("gap_beat_cv_sep_s", "gap_beat_cv_departure"),
    )
    for key in floats:
        if cfg.get(key) is not None:
            rcfg = replace(rcfg, **{key: float(cfg[key])})
    if cfg.get("wingbeat_gap_harmonics") is not None:
        rcfg = replace(rcfg, wingbeat_gap_harmonics=int(cfg.wingbeat_gap_harmonics))
    for key in ("wingbeat", "wingbeat_gaps", "wingbeat_saturation", "scale_vision", "gap_beat_cv"):
        if cfg.get(key) is not None:
            rcfg = replace(rcfg, **{key: bool(cfg[key])})
    if cfg.get("gap_beat_cv_scales") is not None:
        rcfg = replace(rcfg, gap_beat_cv_scales=tuple(float(q) for q in cfg.gap_beat_cv_scales))
    rows: dict[str, list[dict[str, Any]]] = {}
    for root in data:
        clips = root / "clips"
        if not clips.is_dir():
            raise InputError(root, "not a dataset folder (no clips/)")
        for d in sorted(clips.iterdir()):
            r = score_clip(
                d,
                rcfg,
                bool(cfg.always),
                int(cfg.width),
                int(cfg.detail_width),
                bool(cfg.spanning),
                bool(cfg.anchored),
                int(cfg.span_frames),
                int(cfg.span_width),
                None if cfg.anchor_max_deg is None else float(cfg.anchor_max_deg),
                float(cfg.anchor_sigma_scale),
            )
            log.info(str(r))
            rows.setdefault(root.name, []).append(r)
    table = family_table(rows)
    print(table)
    if cfg.out:
        write_text_atomic(cfg.out, table + "\n")
    return table


main = hydra_app("benchmark_repair")(benchmark_repair)

if __name__ == "__main__":
    main()

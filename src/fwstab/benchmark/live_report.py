"""The generated report of ``fwstab benchmark live report_dir=<dir>`` (``make report-live`` writes
``reports/live/``): ``README.md`` with the latency and path-quality tables and where they came from (the command,
the commit, the machine and its load), and ``results.json`` with every figure, written atomically."""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from fwstab.benchmark.report import git_commit
from fwstab.io.atomic import write_text_atomic

LATENCY_HEAD = ["size", "method", "frames in/out", "dropped", "fps out/in", "median ms", "p99 ms", "max ms",
                "target ms", "within target", "CPU ms/frame", "load"]  # fmt: skip
QUALITY_HEAD = ["path", "attenuation dB", "jitter deg/s", "deviation deg", "crop", "frames outside"]


def _md(head: list[str], body: list[list[Any]]) -> list[str]:
    rows = ("| " + " | ".join(map(str, r)) + " |" for r in body)
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head), *rows]


def latency_lines(rows: list[dict[str, Any]]) -> list[str]:
    body = [
        [r["size"], r.get("method", "causal"), f"{r['frames_in']}/{r['frames_out']}", r["dropped"],
         f"{r['fps_out']:.1f}/{r['fps_in']:g}",
         f"{r['latency_median_ms']:.1f}", f"{r['latency_p99_ms']:.1f}", f"{r['latency_max_ms']:.1f}",
         f"{r['budget_ms']:.1f}", "yes" if r["within_budget"] and not r["dropped"] else "no", f"{r['cpu_ms']:.1f}",
         f"{r['load']:.1f}"]
        for r in rows
    ]  # fmt: skip
    return _md(LATENCY_HEAD, body)


def quality_lines(rows: list[tuple[str, dict[str, float]]]) -> list[str]:
    body = [
        [k, f"{r['attenuation_db']:.2f}", f"{r['jitter_deg_s']:.2f}", f"{r['deviation_deg']:.2f}", f"{r['crop']:.3f}",
         f"{r.get('over', 0.0):.1f}"]
        for k, r in rows
    ]  # fmt: skip
    return _md(QUALITY_HEAD, body)


def offline_lines(rows: list[tuple[str, dict[str, float]]]) -> list[str]:
    """The plain live model rows' distance to the offline ``method=model`` path of the same weights."""
    body = [
        [k, f"{r['vs_offline_mean']:.4f}", f"{r['vs_offline_max']:.4f}", f"{r['vs_offline_max_head']:.4f}"]
        for k, r in rows
        if "vs_offline_mean" in r
    ]
    return _md(["live path", "mean deg", "max deg", "max deg before the last 3T/2 frames"], body) if body else []


def _quality_clips(cfg: DictConfig, results: dict[str, Any]) -> str:
    """Which clips the quality rows are on: ``quality_data``'s split, or the generated ones."""
    if cfg.get("quality_data"):
        n = results.get("quality_clips", "the")
        return f"The {n} {cfg.quality_split} clips of `{cfg.quality_data}`"
    v = cfg.quality_video
    return (
        f"{cfg.quality_clips} synthetic clips ({v.width}x{v.height}, {v.duration_s:g} s, seeds from {cfg.quality_seed})"
    )


def markdown(cfg: DictConfig, results: dict[str, Any], command: str) -> str:
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# Live mode: latency and path quality",
        "",
        f"Regenerate with `{cfg.regenerate or command}`; this one came from `{command}`.",
        "",
        f"- written at commit `{git_commit()}`, {now} on {platform.machine()} with {os.cpu_count()} CPU cores",
        f"- `method=causal` look-ahead {cfg.lookahead} frames, live path `{cfg.path}`, fixed zoom {cfg.zoom}, "
        f"x264 {cfg.preset} CRF {cfg.crf} (tune zerolatency)",
    ]
    if cfg.get("model_rows"):
        lines.append(
            f"- `method=model`: the online network frame by frame ({cfg.get('model_checkpoint') or 'online.ckpt'}), "
            f"look-ahead {list(cfg.model_lookaheads)} frames (latency rows: {cfg.model_lookaheads[0]}); its adaptive "
            "path keeps the crop inside the source: `(keeper)` pulls the network's output toward a crop-aware causal "
            "path of the real camera by a share that rises before the boundary and falls back slowly "
            "(`fwstab.live.crop`), `(clamp)` the least amount toward the real camera per frame; its plain path only "
            "counts the frames whose crop leaves the source"
        )
    lines.append("")
    if "latency" in results:
        lines += [
            "## Latency (realtime replay of synthetic clips)",
            "",
            f"Each frame arrives when its readout ends, each IMU sample at its time ({cfg.synth.video.duration_s:g} s "
            "at 60 fps); latency from arrival to output; the target is the look-ahead plus 15 ms. CPU per frame is "
            "the process's (all threads); the load average is the machine's during the run.",
            "",
            *latency_lines(results["latency"]),
            "",
        ]
    if "quality" in results:
        lines += [
            "## Path quality against offline (path level, true IMU offset)",
            "",
            f"{_quality_clips(cfg, results)}; offline rows with the adaptive zoom, "
            "live rows at their fixed zoom; ground-truth attenuation and residual jitter, deviation from the intended "
            "path, crop (1/zoom), frames whose crop leaves the source.",
            "",
            *quality_lines(results["quality"]),
            "",
        ]
        near = offline_lines(results["quality"])
        if near:
            lines += [
                "## The live model against offline `method=model` (the same weights)",
                "",
                "Angle between the plain live path and the offline network's path (`r ⊗ Δ`, no zoom guard) per frame. "
                "At look-ahead 3 the prior's values at the network's two look-ahead steps are provisional; at 5 every "
                "input is final. What remains: the offline preparation's own sync offset (the live run reads the "
                "true one), its decoding without deblocking, and the last 3T/2 frames, whose offline windows depend "
                "on where the clip ends.",
                "",
                *near,
                "",
            ]
    return "\n".join(lines)


def write_report(cfg: DictConfig, results: dict[str, Any], command: str) -> Path:
    """``README.md`` and ``results.json`` under ``cfg.report_dir``; returns the README's path."""
    out = Path(str(cfg.report_dir))
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "results.json", json.dumps({**results, "command": command}, indent=1, default=str) + "\n")
    readme = out / "README.md"
    write_text_atomic(readme, markdown(cfg, results, command))
    return readme

"""The benchmark's report: ``<report_dir>/README.md`` (tables, the commit and command they came from),
``results.json``, ``table.csv``, the figures (:mod:`fwstab.metrics.figures`) and the same in TensorBoard.

Figure choices: the trajectory figure (the paper's Figures 10-11: input / FC head / LSTM / full model) uses
the ``fc_head`` ablation as "FC head", the ``concat_fusion`` ablation (the LSTM head without the
cross-attention fusion) as "LSTM" and ``full``; the stage figure (Figure 12) ``full`` (multi-stage) against
``single_stage``; the clip is ``figures.clip`` or the first clip of category ``figures.category``.
"""

from __future__ import annotations

import csv
import io
import json
import os
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from fwstab.io.atomic import write_text_atomic
from fwstab.metrics import figures as F
from fwstab.metrics.report import COLUMNS, category_table, markdown_table, reference_table

TRAJECTORY_MODELS = {"FC head": "model:fc_head", "LSTM (concat)": "model:concat_fusion", "full model": "model:full"}


def git_commit() -> str:
    """``<sha>`` of HEAD, ``+dirty`` when tracked files outside ``reports/`` have uncommitted changes."""
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(  # reports/ excluded: the report being written is not the code it came from
            ["git", "status", "--porcelain", "-uno", "--", ".", ":(exclude)reports"], capture_output=True, text=True
        ).stdout.strip()
        return sha + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _by(results: list[dict[str, Any]]) -> dict[tuple[str, str], dict[str, Any]]:
    return {(r["clip"], r["method"]): r for r in results}


def _path_npz(r: dict[str, Any] | None) -> dict[str, np.ndarray] | None:
    if not r or r.get("status") != "ok":
        return None
    p = Path(r["video"]).with_name(Path(r["video"]).stem + ".path.npz")
    if not p.is_file():
        return None
    with np.load(p) as z:
        return {k: z[k] for k in z.files}


def _intended(clip_dir: Path, t: np.ndarray, q_real: np.ndarray) -> np.ndarray | None:
    from fwstab.data.clip import Clip
    from fwstab.geometry.rotations import qconj, qmul

    clip = Clip.load(clip_dir)
    if not clip.has_gt:
        return None
    gt = clip.gt()
    align = qmul(q_real[0], qconj(gt.true_track().at(t[:1], extrapolate=True)[0]))
    return qmul(align[None], gt.intended_track().at(t, extrapolate=True))


def _figure_clip(cfg: DictConfig, clips: list[tuple[Path, str]]) -> tuple[Path, str]:
    want = cfg.figures.clip
    for c, cat in clips:
        if want and c.name == str(want):
            return c, cat
    for c, cat in clips:
        if cat == cfg.figures.category:
            return c, cat
    return clips[0]


def make_figures(
    cfg: DictConfig, agg: dict[str, Any], results: list[dict[str, Any]], clips, notes: list[str] | None = None
) -> dict[str, Any]:
    """Build the figures; returns ``{file name: Figure}``. A figure without data is left out, one that fails
    (e.g. the clip's video is unreadable) is left out with a line in ``notes``."""
    notes = [] if notes is None else notes
    by = _by(results)
    figs: dict[str, Any] = {}
    ok_clips = [
        (c, cat) for c, cat in clips if any(by.get((c.name, m), {}).get("status") == "ok" for m in agg["methods"])
    ]
    clip_dir, cat = _figure_clip(cfg, ok_clips or clips)
    builders = {
        "categories.png": lambda: F.category_chart(agg),
        "trajectories.png": lambda: _trajectories(by, agg, clip_dir, cat)[0],
        "stages.png": lambda: _trajectories(by, agg, clip_dir, cat)[1],
        "imu.png": lambda: _imu(clip_dir),
        "frames.png": lambda: _frames(cfg, by, clip_dir, cat),
    }
    for name, build in builders.items():
        try:
            fig = build()
        except Exception as err:  # a figure never costs the report
            notes.append(f"{name} skipped: {str(err).splitlines()[0] if str(err) else type(err).__name__}")
            continue
        if fig is not None:
            figs[name] = fig
    return figs


def _trajectories(by, agg, clip_dir: Path, cat: str):
    cid = clip_dir.name
    # the reference real path from an IMU method (an IMU-free one's real path is in the flow's own frame)
    order = [m for m in ("none", "gyroflow_default", "plain3d", "fixed") if m in agg["methods"]]
    order += [m for m in agg["methods"] if m.startswith("model:")]
    ref = next((p for p in (_path_npz(by.get((cid, m))) for m in order) if p is not None), None)
    if ref is None:
        return None, None
    t, q_real = ref["t"], ref["q_real"]
    qi = _intended(clip_dir, t, q_real)
    paths = {}
    for label, m in {**TRAJECTORY_MODELS, "gyroflow_default": "gyroflow_default"}.items():
        p = _path_npz(by.get((cid, m)))
        if p is not None and len(p["t"]) == len(t):
            paths[label] = p["q_virtual"]
    traj = None
    if paths:
        traj = F.trajectory_figure(
            t, q_real, paths, 0, qi, f"{cid} ({cat}): x-axis rotation (the paper's Figures 10-11)"
        )
    multi, single = (_path_npz(by.get((cid, m))) for m in ("model:full", "model:single_stage"))
    stages = None
    if multi is not None or single is not None:
        rows = {
            k: agg["overall"].get(m, {})
            for k, m in (("multi-stage", "model:full"), ("single stage", "model:single_stage"))
        }
        qm = None if multi is None else multi["q_virtual"]
        qs = None if single is None else single["q_virtual"]
        stages = F.stages_figure(t, q_real, qm, qs, rows, qi)
    return traj, stages


def _imu(clip_dir: Path):
    from fwstab.data.clip import Clip

    clip = Clip.load(clip_dir)
    if not clip.has_imu:
        return None
    imu = clip.imu()
    return F.imu_figure(imu.t, imu.gyro, title=f"{clip_dir.name}: gyro (the paper's Figure 9)")


def _frames(cfg: DictConfig, by, clip_dir: Path, cat: str):
    from fwstab.data.clip import Clip

    clip = Clip.load(clip_dir)
    videos = {"input": clip.video_path}
    for m in cfg.figures.frame_methods:
        r = by.get((clip_dir.name, str(m)))
        if r and r.get("status") == "ok":
            videos[str(m)] = r["video"]
    n = clip.n_frames
    idx = [int(i) for i in cfg.figures.frames if 0 <= int(i) < n] or [0, n // 2, n - 1]
    return F.frames_figure(videos, idx, int(cfg.figures.width), f"{clip_dir.name} ({cat}): input and stabilized")


def _csv(results: list[dict[str, Any]]) -> str:
    keys = [k for k, _, _ in COLUMNS if k != "fps"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["clip", "category", "method", "status", "error", *keys, "fps"])
    for r in results:
        m = r.get("metrics") or {}
        w.writerow(
            [r["clip"], r.get("category"), r["method"], r["status"], r.get("error") or ""]
            + [m.get(k) for k in keys]
            + [r.get("fps")]
        )
    return buf.getvalue()


def write_report(cfg: DictConfig, agg: dict[str, Any], results: list[dict[str, Any]], clips) -> Path:
    out = Path(cfg.report_dir)
    out.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    figs = make_figures(cfg, agg, results, clips, notes)
    for name, fig in figs.items():
        F.save(fig, out / name)
    write_text_atomic(
        out / "results.json", json.dumps({"aggregate": agg, "runs": results}, indent=2, default=str) + "\n"
    )
    write_text_atomic(out / "table.csv", _csv(results))
    write_text_atomic(out / "README.md", _markdown(cfg, agg, results, clips, list(figs), notes))
    if cfg.tensorboard:
        _tensorboard(Path(cfg.work_dir) / "tb" / out.name, agg, figs)
    print(f"report: {out / 'README.md'}")
    return out


def _tensorboard(logdir: Path, agg: dict[str, Any], figs: dict[str, Any]) -> None:
    from torch.utils.tensorboard import SummaryWriter

    for old in logdir.glob("events.out.tfevents.*"):  # one report per logdir: the previous one is replaced
        old.unlink()
    w = SummaryWriter(str(logdir))
    try:
        for m, row in agg["overall"].items():
            for k, _, _ in COLUMNS:
                if row.get(k) is not None:
                    w.add_scalar(f"benchmark/{k}/{m}", row[k], 0)
        w.add_text("benchmark/table", markdown_table(agg), 0)
        for name, fig in figs.items():
            w.add_figure(f"benchmark/{Path(name).stem}", fig, 0, close=False)
    finally:
        w.close()


def _markdown(cfg: DictConfig, agg, results, clips, fig_names: list[str], notes: list[str]) -> str:
    ok = [r for r in results if r["status"] == "ok"]
    ev = [r["seconds"]["evaluate"] for r in ok if isinstance(r.get("seconds"), dict)]
    frames = [r.get("frames", 0) for r in ok]
    from fwstab.data.clip import Clip

    size = "size unknown (no readable clip)"
    for c, _ in clips:
        try:
            clip = Clip.load(c)
            info = clip.video_info()
        except Exception:  # an unreadable clip is a failed row already
            continue
        size = f"{info.width}x{info.height} @ {float(info.fps):g} fps, {clip.n_frames} frames ({c.name})"
        break
    lines = [
        "# Benchmark report",
        "",
        f"Regenerate with `{cfg.get('regenerate') or command()}`; this one came from `{command()}`.",
        "",
        f"- runs computed at commit(s) {', '.join(f'`{c}`' for c in sorted({str(r.get('commit')) for r in results}))}",
        f"- report written at commit `{git_commit()}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on "
        f"{platform.machine()} with {os.cpu_count()} CPU cores",
        f"- clips: {len(agg['clips'])} ({', '.join(f'{c.name} ({cat})' for c, cat in clips)}); {size}",
        f"- methods: {', '.join(agg['methods'])}; all in-house methods share the warp and zoom "
        f"(`conf/stabilize.yaml` + `{' '.join(str(o) for o in cfg.stabilize_overrides) or 'no overrides'}`)",
        "- models: " + ", ".join(f"{k}: `{v}`" for k, v in agg.get("models", {}).items()),
        "- models trained with: " + _trained_with(agg.get("models", {})),
        f"- evaluation: SIFT at {cfg.features.eval_width} px wide; mean {np.mean(ev):.1f} s per run of "
        f"{np.mean(frames):.0f} frames (input features cached per clip)"
        if ev
        else "- evaluation: no runs",
        "- fps: frames / wall seconds of the whole stabilize call (the whole-flight sync, path, zoom, warp, encode), "
        "on this machine",
        "",
        "## Table 2 shape (mean over clips)",
        "",
        "Stability is the paper's (min of the translation and rotation ratios); `stab. (mean)` their mean;",
        "distortion is the minimum over frames (`dist. (mean)` the mean); crop the mean ratio. Ground truth",
        "(synthetic clips): residual jitter of the virtual camera vs the intended path, its attenuation",
        "against the input (mean of per-clip dB), RMS deviation from the intended path, rolling-shutter wobble.",
        "",
        markdown_table(agg),
        "",
    ]
    failed = [r for r in results if r["status"] != "ok"]
    if failed:
        lines += ["Failed runs:", ""] + [f"- {r['clip']} / {r['method']}: {r['error']}" for r in failed] + [""]
    for key, label in (("stability", "Stability"), ("distortion", "Distortion"), ("cropping", "Crop")):
        lines += [f"## {label} per category (the paper's Figure 6)", "", category_table(agg, key), ""]
    lines += [
        "## The paper's Table 2 (its FWStab test set; for reference, not the same clips)",
        "",
        reference_table(),
        "",
    ]
    lines += ["## Figures", ""] + [f"![{n}]({n})" for n in fig_names] + [""] + [f"- {n}" for n in notes]
    lines += ["## Configuration", "", "```yaml", OmegaConf.to_yaml(_public(cfg)).strip(), "```", ""]
    return "\n".join(lines)


def _trained_with(models: dict[str, str | None]) -> str:
    """Each model's training overrides as recorded beside it by the benchmark (else: given as a checkpoint)."""
    out = []
    for name, ck in models.items():
        f = Path(ck).parent.parent / "benchmark_train.json" if ck else None
        if f is not None and f.is_file():
            out.append(f"{name}: `{' '.join(json.loads(f.read_text())['train_overrides'])}`")
        else:
            out.append(f"{name}: {'given checkpoint' if ck else 'none'}")
    return "; ".join(out)


def command(prefix: str = "fwstab benchmark") -> str:
    """The command line that ran: ``prefix`` and the Hydra run's overrides (none outside a Hydra run)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        args = list(HydraConfig.get().overrides.task)
    except (ImportError, ValueError):
        args = []
    return " ".join([prefix, *args])


def _public(cfg: DictConfig) -> DictConfig:
    c = OmegaConf.to_container(cfg, resolve=True)
    for k in ("hydra", "synth", "motion"):
        c.pop(k, None)
    return OmegaConf.create(c)

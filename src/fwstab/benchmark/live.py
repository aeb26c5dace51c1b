"""``fwstab benchmark live``: the live mode's latency on replayed 720p60 and 1080p60 clips, and its path quality.

**Latency** (``latency=true``): for each entry of ``sizes`` a synthetic clip (``synth/video=hd`` settings at
that size, ``synth.video.duration_s`` long, rendered once into ``cache_dir`` as ``fwstab benchmark
throughput`` renders its clip) is replayed through the live loop at its real pace (``realtime``: each frame
arrives when its readout ends, each IMU sample at its time), with the ``method`` (``causal``: ``lookahead``
frames) and the live ``path`` at ``zoom``; per frame the latency from arrival to output is measured. The
table: frames in / out (dropped), the output rate against the source's, the latency median / p99 / max
against the target (the look-ahead + 15 ms), and the process's CPU time per frame (all threads: on a shared
machine the wall-clock figures move with the load, the CPU cost much less; the load average is printed).

**Quality** (``quality=true``): path level, no video (as ``fwstab benchmark paths``): on ``quality_clips``
synthetic clips (``quality_video`` size), or ``quality_data``'s ``quality_split`` clips (e.g. the synthetic test
split; the true IMU offset either way, so only the paths differ), offline
``gyroflow_default`` and ``causal`` (lookahead 3) with the adaptive zoom beside the live paths (``plain`` and
``adaptive`` with each of ``crops``, the crop keeper's knobs ``keeper``) at look-aheads ``lookaheads`` and the
fixed ``zoom``: residual jitter and attenuation against the ground truth
(:func:`fwstab.metrics.evaluate.ground_truth_metrics`), the mean crop, and the frames whose crop leaves the source
(exact :func:`fwstab.warp.zoom.crop_inside`).

**The model** (``model_rows=true``): the same with ``fwstab live method=model`` (the shipped online weights, or
``model_checkpoint``): latency rows at ``model_lookaheads[0]`` frames beside the causal ones, and quality rows
for each of ``model_lookaheads`` (replays through the live loop, not paced; ``path=adaptive`` with each of
``crops``: the :class:`~fwstab.live.crop.CropKeeper` and the per-frame clamp) beside offline ``method=model``
with the same weights; the plain live rows also get their distance to the offline path (``r ⊗ Δ``, no zoom guard).

**Report** (``report_dir=<dir>``; ``make report-live`` writes ``reports/live/``): both tables as markdown with the
command, commit and machine, and ``results.json`` (:mod:`fwstab.benchmark.live_report`).
"""

from __future__ import annotations

import logging
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import hydra_app
from fwstab.benchmark.pathlevel import (
    GT_KEYS,
    clip_source,
    conf_method,
    path_options,
    plan_clip,
    plan_scores,
    print_table,
    quiet,
)
from fwstab.benchmark.throughput import synthetic_clip
from fwstab.io.encoder import EncoderSettings
from fwstab.live.feed import replay_feed
from fwstab.live.path import CropBudget
from fwstab.live.run import LiveOptions, causal_stream, live_path, run_live
from fwstab.methods.contract import PlanContext
from fwstab.smoothing.causal import Causal
from fwstab.warp.zoom import border_points, crop_inside, lens_valid

log = logging.getLogger(__name__)


def live_model(cfg: DictConfig) -> Any:
    """The ``method=model`` of the model rows: ``model_checkpoint`` (null: the shipped online weights)."""
    from fwstab.methods.model import Model
    from fwstab.weights import ONLINE_NAME, shipped_checkpoint

    return Model(str(cfg.get("model_checkpoint") or shipped_checkpoint(ONLINE_NAME)))


def latency_rows(cfg: DictConfig) -> list[dict[str, Any]]:
    rows = []
    model = live_model(cfg) if cfg.get("model_rows") else None
    for w, h in cfg.sizes:
        c = OmegaConf.to_container(cfg, resolve=True)
        c["synth"]["video"].update(width=int(w), height=int(h))
        clip = synthetic_clip(OmegaConf.create(c))
        for m in (None, model) if model is not None else (None,):
            with tempfile.TemporaryDirectory(dir=cfg.cache_dir) as tmp:
                feed = replay_feed(str(clip), None, realtime=True)
                enc = EncoderSettings(preset=str(cfg.preset), crf=int(cfg.crf))
                opts = LiveOptions(
                    zoom=float(cfg.zoom), path=str(cfg.path), status=False, overwrite=True, encoder=enc,
                    model_lookahead=None if m is None else int(cfg.model_lookaheads[0]),
                )  # fmt: skip
                load0 = os.getloadavg()[0]
                stream = causal_stream(float(cfg.time_constant), int(cfg.lookahead)) if m is None else None
                res = run_live(feed, stream, f"{tmp}/o.mp4", opts, model=m)
            s = res.summary()
            s.update(size=f"{w}x{h}", fps_in=res.stats.fps, cpu_ms=s["cpu_ms_per_frame"])
            s["method"] = f"causal L={cfg.lookahead}" if m is None else f"model L={res.stats.lookahead}"
            s["load"] = (load0 + os.getloadavg()[0]) / 2
            rows.append(s)
    return rows


def _live_virtual(
    kind: str, crop: str, L: int, tau: float, zoom: float, ctx: PlanContext, keeper: dict
) -> tuple[np.ndarray, Any, Any]:
    src = ctx.source
    real = ctx.real_path()
    budget = CropBudget(src.camera, zoom, src.camera.width, src.camera.height, ctx.rows)
    path = live_path(Causal(tau, L).stream(), LiveOptions(zoom=zoom, path=kind, crop=crop, **keeper), budget)
    out = [v for i in range(len(real.t)) for v in path.push(real.t[i], real.q_mid[i], real.q_rows[i])]
    return np.asarray(out + path.finish()), real, path.counts


def _keeper(cfg: DictConfig) -> dict[str, float]:
    """The crop keeper's knobs of the live rows (``keeper``: :class:`~fwstab.live.run.LiveOptions` keys)."""
    return {str(k): float(v) for k, v in (cfg.get("keeper") or {}).items()}


def _row_name(kind: str, crop: str) -> str:
    return kind if kind == "plain" else f"{kind} ({crop})"


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(2 * np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", a, b)), 0.0, 1.0)))


def _model_rows(cfg: DictConfig, model: Any, clip: Any, src: Any, opts: Any, table: dict) -> None:
    """The model's rows of one clip: offline ``method=model`` (its plan as ``fwstab stabilize`` makes it, the
    adaptive zoom), and each live replay (``fwstab live method=model``, not paced) at each zoom, path and
    look-ahead (``path=adaptive``: each of ``crops``, the crop keeper and the per-frame clamp); a plain
    live row also gets its distance to the offline path of the same weights (``r ⊗ Δ``,
    no zoom guard): mean and max over the frames, and max over the frames before the last ``3 T / 2``."""
    planned = plan_clip(src, model, opts)
    table.setdefault("offline model (online weights)", []).append(plan_scores(clip, planned))
    guard, model.zoom_guard = model.zoom_guard, False  # the network's own path (the adaptive zoom follows it)
    try:
        table.setdefault("offline model, no zoom guard", []).append(plan_scores(clip, plan_clip(src, model, opts)))
    finally:
        model.zoom_guard = guard
    offline = model.plan(planned.ctx).q_virtual
    T = int(model.cfg["window"]["length"])
    runs = [(k, c) for k in cfg.paths for c in ([str(c) for c in cfg.crops] if k == "adaptive" else ["keeper"])]
    keeper = _keeper(cfg)
    for zoom in cfg.quality_zooms:
        for kind, crop in runs:
            for L in cfg.model_lookaheads:
                with tempfile.TemporaryDirectory(dir=cfg.cache_dir) as tmp:
                    feed = replay_feed(str(clip.dir), None, time_offset=src.time_offset)
                    o = LiveOptions(
                        zoom=float(zoom), path=str(kind), crop=crop, status=False, model_lookahead=int(L), **keeper
                    )
                    res = run_live(feed, None, f"{tmp}/o.mp4", o, model=model)
                row = _live_scores(clip, src, res.t, res.q_virtual, res.q_real, planned.ctx, float(zoom))
                row["pulled"] = res.path.pulled
                if kind == "plain":
                    d = _angle_deg(res.q_virtual, offline)
                    row.update(vs_offline_mean=float(d.mean()), vs_offline_max=float(d.max()))
                    row["vs_offline_max_head"] = float(d[: len(d) - 3 * T // 2].max())
                table.setdefault(f"live model {_row_name(kind, crop)} L={L} zoom {zoom:g}", []).append(row)


def _live_scores(clip, src, t, qv, q_real, ctx: PlanContext, zoom: float) -> dict[str, float]:
    from fwstab.metrics.evaluate import ground_truth_metrics

    real = ctx.real_path()
    g = ground_truth_metrics(clip, {"t": t, "q_virtual": qv, "q_real": q_real, "frames": np.arange(len(qv))})
    w, h = src.camera.width, src.camera.height
    z = torch.full((len(qv),), zoom, dtype=torch.float64)
    pts, valid = border_points(w, h, 32), lens_valid(src.camera)
    qv_t, qr_t = torch.as_tensor(np.asarray(qv)), torch.as_tensor(real.q_rows)
    inside = crop_inside(src.camera, z, qv_t, qr_t, width=w, height=h, points=pts, valid=valid)
    row = {k: float(g[k]) for k in GT_KEYS}
    row.update(crop=1.0 / zoom, over=int((~inside).sum().item()))
    return row


def quality_dataset_clips(cfg: DictConfig) -> list[Path]:
    """``quality_data``'s clips of ``quality_split`` (e.g. the synthetic test split), or none (then the quality clips
    are generated); a split without clips is one error line."""
    if not cfg.get("quality_data"):
        return []
    from fwstab.data.dataset import Dataset
    from fwstab.errors import InputError

    ds = Dataset.load(str(cfg.quality_data))
    clips = [c.dir for c in ds.clips(str(cfg.quality_split))]
    if not clips:
        raise InputError(ds.root, f"the dataset has no {cfg.quality_split} clips (quality_split=)")
    return clips


def quality_rows(cfg: DictConfig) -> list[tuple[str, dict[str, float]]]:
    from fwstab.data.clip import Clip
    from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO
    from fwstab.synth.generate import ClipSpec, VideoConfig, generate_clip
    from fwstab.synth.scene import procedural_scene

    root = Path(cfg.cache_dir) / "live-quality"
    Path(cfg.cache_dir).mkdir(parents=True, exist_ok=True)  # (the model rows' outputs go there)
    v = cfg.quality_video
    clips = quality_dataset_clips(cfg)
    for i in range(0 if clips else int(cfg.quality_clips)):
        cat, seed = cfg.categories[i % len(cfg.categories)], int(cfg.quality_seed) + i
        d = root / f"{cat}-{seed}-{v.width}x{v.height}-{v.duration_s:g}s"
        if not (d / "meta.yaml").exists():
            video = VideoConfig(width=v.width, height=v.height, fps=60.0, duration_s=v.duration_s)
            generate_clip(d, ClipSpec(cat, seed, video), WALKSNAIL_AVATAR_PRO, procedural_scene)
        clips.append(d)
    opts = path_options(OmegaConf.create({"sync": "truth"}))
    table: dict[str, list[dict[str, float]]] = {}
    tau = float(cfg.time_constant)
    crops = [str(c) for c in cfg.crops]
    runs = [(k, c) for k in cfg.paths for c in (crops if k == "adaptive" else ["keeper"])]
    live_rows = [(float(z), k, c, int(n)) for z in cfg.quality_zooms for k, c in runs for n in cfg.lookaheads]
    keeper = _keeper(cfg)
    model = live_model(cfg) if cfg.get("model_rows") else None
    for d in clips:
        clip = Clip.load(d)
        src = clip_source(clip, "truth")
        with quiet("fwstab"):
            for name, over in (
                ("offline gyroflow_default", ["method=gyroflow_default"]),
                ("offline causal L=3", ["method=causal", "method.lookahead=3"]),
            ):
                planned = plan_clip(src, conf_method(over, name), opts)
                table.setdefault(name, []).append(plan_scores(clip, planned))
        ctx = PlanContext(src, (0, src.n_frames), np.linspace(0, src.camera.height - 1.0, 17))
        for zoom, kind, crop, L in live_rows:
            qv, real, counts = _live_virtual(kind, crop, L, tau, zoom, ctx, keeper)
            row = _live_scores(clip, src, real.t, qv, real.q_mid, ctx, zoom)
            row["pulled"] = counts.pulled
            table.setdefault(f"live {_row_name(kind, crop)} L={L} zoom {zoom:g}", []).append(row)
        if model is not None:
            with quiet("fwstab"):
                _model_rows(cfg, model, clip, src, opts, table)
    return [(k, {c: float(np.mean([r[c] for r in rs])) for c in rs[0]}) for k, rs in table.items()]


def benchmark_live(cfg: DictConfig) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if cfg.latency:
        rows = latency_rows(cfg)
        out["latency"] = rows
        head = ["size", "method", "frames in/out", "dropped", "fps out/in", "median ms", "p99 ms", "max ms",
                "target ms", "ok", "CPU ms/frame", "load"]  # fmt: skip
        print_table(
            f"fwstab live, realtime replay, path={cfg.path}, zoom {cfg.zoom}",
            head,
            [[r["size"], r.get("method", "causal"), f"{r['frames_in']}/{r['frames_out']}", r["dropped"],
              f"{r['fps_out']:.1f}/{r['fps_in']:g}",
              r["latency_median_ms"], r["latency_p99_ms"], r["latency_max_ms"], r["budget_ms"],
              "yes" if r["within_budget"] and not r["dropped"] else "no", r["cpu_ms"], r["load"]] for r in rows],
            digits=1,
        )  # fmt: skip
    if cfg.quality:
        rows_q = quality_rows(cfg)
        out["quality"] = rows_q
        out["quality_clips"] = len(quality_dataset_clips(cfg)) or int(cfg.quality_clips)
        which = f"{cfg.quality_data} ({cfg.quality_split})" if cfg.get("quality_data") else "synthetic"
        head = ["path", "attenuation dB", "jitter deg/s", "input jitter", "deviation deg", "crop", "frames outside"]
        print_table(
            f"path quality on {out['quality_clips']} {which} clips (true offset)",
            head,
            [[k, r["attenuation_db"], r["jitter_deg_s"], r["input_jitter_deg_s"], r["deviation_deg"], r["crop"],
              r.get("over", 0.0)] for k, r in rows_q],
        )  # fmt: skip
        near = [(k, r) for k, r in rows_q if "vs_offline_mean" in r]
        if near:
            print_table(
                "live method=model (path=plain) against offline method=model, the same weights (deg)",
                ["path", "mean", "max", "max before the last 3T/2 frames"],
                [[k, r["vs_offline_mean"], r["vs_offline_max"], r["vs_offline_max_head"]] for k, r in near],
                digits=4,
            )
    if cfg.get("report_dir"):
        from fwstab.benchmark.live_report import write_report
        from fwstab.benchmark.report import command

        print(f"report: {write_report(cfg, out, command('fwstab benchmark live'))}")
    return out


main = hydra_app("benchmark_live")(benchmark_live)

if __name__ == "__main__":
    main()

"""Score a stabilized video against its input (SPEC 7): the paper's metrics and, on synthetic clips, the
ground-truth metrics. The library behind ``fwstab evaluate``.

**Frame pairing.** Output frame ``k`` is paired with input frame ``k`` for cropping / distortion (the
homography input -> output of the same frame), or with input frame ``frames[k]`` when the virtual-path file
lists ``frames`` (a partial stabilization). Stability uses the homographies between consecutive output
frames. Both videos are resized to the evaluation width keeping their aspect ratio
(:mod:`fwstab.metrics.features`), so an output at another size, or cropped and scaled back, is measured at
one resolution; the input's features are cached and reused by every method evaluated on it.

**Speed**: the cost is SIFT on both videos at ``eval_width`` plus two brute-force matchings per output
frame (growing with the square of the keypoint count), so the default width of 320 is the trade-off; the
README gives the measured times and the scores at other widths.

**Ground truth** (a synthetic clip, SPEC 4, plus the stabilizer's virtual path): a ``.npz`` with

- ``t (N,)``: the time (video clock, s) each output frame's virtual camera holds for, e.g. the mid-row
  time of its input frame; ``q_virtual (N, 4)``: the virtual camera (w, x, y, z, camera-to-world);
- optional ``q_real (N, 4)``: the real camera orientation at ``t`` as the method saw it, in the same world
  frame as ``q_virtual`` (e.g. the integrated gyro). With it the effective virtual camera in the
  ground-truth world is exact, ``q_true ⊗ q_real^-1 ⊗ q_virtual``
  (:func:`~fwstab.metrics.ground_truth.effective_virtual`); without it the path's world frame is aligned to
  the intended path by the best constant rotation, so the deviation then excludes a constant offset (noted);
- optional ``rows (R,)`` (source rows, px) and ``q_rows (N, R, 4)``: the per-row real orientations the warp
  assumed (same world frame); needed for the output's rolling-shutter wobble (else it is skipped, noted);
- optional ``frames (N,)``: the input frame index of each output frame (default ``0..N-1``).

:func:`save_virtual_path` writes this file. The metrics: residual jitter (deg/s, RMS of the rate of the
deviation from the intended path, :func:`~fwstab.metrics.ground_truth.jitter_deg_s`) of the output and of
the input (the true camera), the attenuation ``20 log10(in / out)`` dB, the RMS deviation from the intended
path (deg) of both, and the rolling-shutter wobble (deg, per frame the largest rotation of any row's
effective camera relative to the centre row, :func:`~fwstab.metrics.ground_truth.rs_wobble_deg`; mean and
max over frames) of the output and of the input (``gt/rows.npy``: what an uncorrected warp leaves).
"""

from __future__ import annotations

import itertools
import math
import os
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from fwstab.errors import InputError
from fwstab.io.atomic import atomic_file
from fwstab.io.video import probe_video
from fwstab.metrics.features import (
    FeatureConfig,
    PairResult,
    estimate_homography,
    eval_size,
    iter_video_features,
    video_features,
)
from fwstab.metrics.scores import cropping_score, distortion_score, stability_score

PATH_KEYS_REQUIRED = ("t", "q_virtual")


def save_virtual_path(
    file: str | os.PathLike[str],
    t: np.ndarray,
    q_virtual: np.ndarray,
    q_real: np.ndarray | None = None,
    rows: np.ndarray | None = None,
    q_rows: np.ndarray | None = None,
    frames: np.ndarray | None = None,
) -> Path:
    """Write a virtual-path file for the ground-truth metrics (keys in the module docstring), atomically."""
    arrs: dict[str, np.ndarray] = {"t": np.asarray(t, np.float64), "q_virtual": np.asarray(q_virtual, np.float64)}
    for k, v in (("q_real", q_real), ("rows", rows), ("q_rows", q_rows), ("frames", frames)):
        if v is not None:
            arrs[k] = np.asarray(v, np.int64 if k == "frames" else np.float64)
    _check_path_arrays(arrs, file)
    file = Path(file)
    with atomic_file(file) as tmp:
        np.savez(tmp, **arrs)
    return file


def _check_path_arrays(z: dict[str, np.ndarray], where) -> None:
    for k in PATH_KEYS_REQUIRED:
        if k not in z:
            raise InputError(where, f"virtual path file has no '{k}' (needs t, q_virtual; see fwstab.evaluate)")
    n = len(z["t"])
    if z["q_virtual"].shape != (n, 4):
        raise InputError(where, f"q_virtual must be ({n}, 4), got {z['q_virtual'].shape}")
    if "q_real" in z and z["q_real"].shape != (n, 4):
        raise InputError(where, f"q_real must be ({n}, 4), got {z['q_real'].shape}")
    if ("rows" in z) != ("q_rows" in z):
        raise InputError(where, "rows and q_rows go together")
    if "q_rows" in z and z["q_rows"].shape != (n, len(z["rows"]), 4):
        raise InputError(where, f"q_rows must be ({n}, {len(z['rows'])}, 4), got {z['q_rows'].shape}")
    if "frames" in z and z["frames"].shape != (n,):
        raise InputError(where, f"frames must be ({n},), got {z['frames'].shape}")
    for k, v in z.items():
        if not np.isfinite(v).all():
            raise InputError(where, f"non-finite values in '{k}'")


def load_virtual_path(file: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    p = Path(file)
    if not p.is_file():
        raise InputError(p, "virtual path file not found")
    try:
        with np.load(p, allow_pickle=False) as z:
            arrs = {k: np.asarray(z[k]) for k in z.files}
    except (OSError, ValueError) as err:
        raise InputError(p, f"unreadable virtual path file ({err})") from None
    _check_path_arrays(arrs, p)
    return arrs


# ------------------------------------------------------------------------------------- paper's metrics
def _fail_list(results: list[PairResult]) -> list[int]:
    return [i for i, r in enumerate(results) if r.H is None]


def homography_series(
    input_video: str | os.PathLike[str],
    output_video: str | os.PathLike[str],
    cfg: FeatureConfig,
    pair_frames: np.ndarray | None = None,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """The SIFT homographies: input->output per output frame and output->output per consecutive pair.

    Returns ``{"in_out": [PairResult], "consecutive": [PairResult], "input_cached": bool, ...}``. The input's
    features come from / go to the cache (``cfg.cache``) and are computed in a background thread while the
    output is decoded and its features computed (once: each output frame is matched with its input frame
    and with the next output frame); consecutive pairs are matched as they arrive (``cfg.workers`` threads),
    input->output pairs once the input's features are ready."""
    t0 = time.perf_counter()

    def input_features():
        fin, cached = video_features(input_video, cfg, progress=progress)
        return fin, cached, time.perf_counter() - t0

    consec: list[Future] = []
    outs: list[tuple[np.ndarray, np.ndarray]] = []
    out_size = None
    with ThreadPoolExecutor(1) as in_pool, ThreadPoolExecutor(max(1, int(cfg.workers))) as pool:
        fin_job = in_pool.submit(input_features)
        for _, pts, desc, ssz in iter_video_features(output_video, cfg):
            out_size = ssz
            if outs:
                consec.append(pool.submit(estimate_homography, outs[-1], (pts, desc), cfg))
            outs.append((pts, desc))
            if progress is not None:
                progress(1)
        fin, cached, t_in = fin_job.result()
        in_out: list[Future] = []
        skipped_in_out: list[int] = []
        for k, cur in enumerate(outs):
            j = int(pair_frames[k]) if pair_frames is not None and k < len(pair_frames) else k
            if 0 <= j < len(fin):
                in_out.append(pool.submit(estimate_homography, fin.frame(j), cur, cfg))
            else:
                skipped_in_out.append(k)
        # the input's own consecutive pairs (the frames the output's are paired with): its stability and motion,
        # printed beside the output's so the gain shows
        paired = [
            int(pair_frames[k]) if pair_frames is not None and k < len(pair_frames) else k for k in range(len(outs))
        ]
        paired = [j for j in paired if 0 <= j < len(fin)]
        ii = [pool.submit(estimate_homography, fin.frame(a), fin.frame(b), cfg) for a, b in itertools.pairwise(paired)]
        res_io = [f.result() for f in in_out]
        res_oo = [f.result() for f in consec]
        res_ii = [f.result() for f in ii]
    if out_size is None:
        raise InputError(output_video, "no video frames")
    return {
        "in_out": res_io,
        "consecutive": res_oo,
        "input_consecutive": res_ii,
        "input_cached": cached,
        "n_input": len(fin),
        "n_output": len(res_oo) + 1,
        "unpaired_output_frames": skipped_in_out,
        "eval_size_input": [fin.width, fin.height],
        "eval_size_output": list(eval_size(out_size[0], out_size[1], int(cfg.eval_width))),
        "seconds_input_features": t_in,
        "seconds_total": time.perf_counter() - t0,
    }


def _f(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def frame_motion_px(H_consecutive: list[np.ndarray | None], size: tuple[int, int]) -> float | None:
    """Median over consecutive pairs of the mean displacement (px, evaluation size) of the frame's four corners
    under the pair's homography: how much the picture moves from frame to frame (failed pairs left out)."""
    w, h = size
    c = np.array([[0, 0, 1], [w - 1, 0, 1], [w - 1, h - 1, 1], [0, h - 1, 1]], dtype=np.float64).T
    moves = []
    for H in H_consecutive:
        if H is None:
            continue
        m = H @ c
        if np.any(np.abs(m[2]) < 1e-9):
            continue
        moves.append(float(np.linalg.norm(m[:2] / m[2] - c[:2], axis=0).mean()))
    return float(np.median(moves)) if moves else None


def paper_metrics(series: dict[str, Any]) -> dict[str, Any]:
    """Stability / distortion / cropping and the failed pairs, from :func:`homography_series`' result; the
    input's own stability and frame-to-frame motion beside the output's (``input_scores``)."""
    H_io = [r.H for r in series["in_out"]]
    H_oo = [r.H for r in series["consecutive"]]
    H_ii = [r.H for r in series.get("input_consecutive", [])]
    crop, dist, stab = cropping_score(H_io), distortion_score(H_io), stability_score(H_oo)
    f_io, f_oo = _fail_list(series["in_out"]), _fail_list(series["consecutive"])
    own = stability_score(H_ii) if len(H_ii) > 1 else None
    inp = {
        "stability": None if own is None else {"min": _f(own.min), "mean": _f(own.mean)},
        "motion_px": frame_motion_px(H_ii, tuple(series["eval_size_input"])),
    }
    return {
        "input_scores": inp,
        "motion_px": frame_motion_px(H_oo, tuple(series["eval_size_output"])),
        "stability": {
            "min": _f(stab.min),
            "mean": _f(stab.mean),
            "translation": _f(stab.translation),
            "rotation": _f(stab.rotation),
        },
        "distortion": {"min": _f(dist.min), "mean": _f(dist.mean)},
        "cropping": {"mean": _f(crop.mean), "min": _f(crop.min), "mean_public": _f(crop.mean_public)},
        "failed_pairs": {
            "total": len(f_io) + len(f_oo),
            "input_output": {"count": len(f_io), "frames": f_io, "of": len(H_io)},
            "consecutive": {"count": len(f_oo), "pairs": f_oo, "of": len(H_oo)},
            "handling": "crop/distortion: frame excluded; stability: identity step (no motion)",
        },
        "matches": {
            "input_output_median_inliers": _f(
                float(np.median([r.inliers for r in series["in_out"]])) if series["in_out"] else math.nan
            ),
            "consecutive_median_inliers": _f(
                float(np.median([r.inliers for r in series["consecutive"]])) if series["consecutive"] else math.nan
            ),
        },
    }


# -------------------------------------------------------------------------------------- ground truth
def ground_truth_metrics(clip, vpath: dict[str, np.ndarray], fps: float | None = None) -> dict[str, Any]:
    """Residual jitter, attenuation, deviation and rolling-shutter wobble (module docstring) of the virtual
    path ``vpath`` (:func:`load_virtual_path`) on the synthetic ``clip`` (a :class:`~fwstab.data.Clip`)."""
    import torch

    from fwstab.geometry.quaternion import quat_conj, quat_mean, quat_mul, quat_normalize
    from fwstab.metrics.ground_truth import (
        attenuation_db,
        deviation_deg,
        effective_virtual,
        jitter_deg_s,
        rs_wobble_deg,
    )

    gt = clip.gt()
    notes: list[str] = []
    t = vpath["t"]
    n = len(t)
    if fps is None:
        fps = 1.0 / float(np.median(np.diff(t))) if n > 1 else float(clip.meta.fps or 0.0)
    qv = quat_normalize(torch.as_tensor(vpath["q_virtual"], dtype=torch.float64))
    q_true = torch.as_tensor(gt.true_track().at(t, extrapolate=True))
    q_int = torch.as_tensor(gt.intended_track().at(t, extrapolate=True))
    if "q_real" in vpath:
        q_real = quat_normalize(torch.as_tensor(vpath["q_real"], dtype=torch.float64))
        q_eff = effective_virtual(q_true, q_real, qv)
        alignment = "exact (q_real)"
    else:
        A = quat_mean(quat_mul(q_int, quat_conj(qv)))
        q_eff = quat_mul(A.expand_as(qv), qv)
        alignment = "best constant rotation to the intended path (no q_real)"
        notes.append(
            "the path file has no q_real: its world frame was aligned to the intended path by a constant "
            "rotation (the deviation excludes a constant offset)"
        )
    jit_out = jitter_deg_s(q_eff, q_int, fps)
    jit_in = jitter_deg_s(q_true, q_int, fps)
    out: dict[str, Any] = {
        "frames": n,
        "fps": float(fps),
        "alignment": alignment,
        "jitter_deg_s": float(jit_out),
        "input_jitter_deg_s": float(jit_in),
        "attenuation_db": float(attenuation_db(jit_in, jit_out)),
        "deviation_deg": float(deviation_deg(q_eff, q_int)),
        "input_deviation_deg": float(deviation_deg(q_true, q_int)),
    }
    frames = vpath["frames"].astype(np.int64) if "frames" in vpath else np.arange(n)
    rows_file = clip.dir / "gt" / "rows.npy"
    if not rows_file.exists():
        notes.append(f"{rows_file} not found: rolling-shutter wobble skipped")
        out.update(wobble_deg=None, wobble_max_deg=None, input_wobble_deg=None, input_wobble_max_deg=None)
        out["notes"] = notes
        return out
    rows_all = np.load(rows_file, mmap_mode="r")  # (N_in, H, 4) true orientation of every row
    if frames.max(initial=0) >= rows_all.shape[0] or frames.min(initial=0) < 0:
        raise InputError(
            rows_file, f"the path's frames reach {int(frames.max())}, the clip has {rows_all.shape[0]} frames"
        )
    H = rows_all.shape[1]
    step = max(1, H // 64)  # the input's wobble on a subset of rows (it is smooth along the frame)
    sub = np.unique(np.r_[np.arange(0, H, step), H - 1, H // 2])
    qt_rows = torch.as_tensor(np.asarray(rows_all[frames][:, sub], dtype=np.float64))
    c = int(np.searchsorted(sub, H // 2))
    w_in = rs_wobble_deg(qt_rows, qt_rows[:, c : c + 1], center=c)
    out["input_wobble_deg"] = float(w_in.mean())
    out["input_wobble_max_deg"] = float(w_in.max())
    if "q_rows" in vpath:
        r = np.clip(np.round(vpath["rows"]).astype(np.int64), 0, H - 1)
        qt = torch.as_tensor(np.asarray(rows_all[frames][:, r], dtype=np.float64))
        qu = quat_normalize(torch.as_tensor(vpath["q_rows"], dtype=torch.float64))
        cr = int(np.argmin(np.abs(r - H // 2)))
        w_out = rs_wobble_deg(qt, qu, center=cr)
        out["wobble_deg"] = float(w_out.mean())
        out["wobble_max_deg"] = float(w_out.max())
    else:
        out["wobble_deg"] = out["wobble_max_deg"] = None
        notes.append(
            "the path file has no rows/q_rows (the warp's per-row real orientations): output "
            "rolling-shutter wobble skipped"
        )
    out["notes"] = notes
    return out


# ----------------------------------------------------------------------------------------- everything
def resolve_input(input: str | os.PathLike[str], gt: str | os.PathLike[str] | None):
    """``(input video, ground-truth Clip or None)`` from a video file or a clip folder (+ ``gt=`` clip)."""
    from fwstab.data import Clip

    p = Path(input)
    clip = None
    if p.is_dir():
        clip = Clip.load(p)
        video = clip.video_path
    elif p.exists():
        video = p
    else:
        raise InputError(p, "input not found (a video file or a clip folder)")
    gt_clip = Clip.load(gt) if gt not in (None, "") else (clip if clip is not None and clip.has_gt else None)
    if gt_clip is not None and not gt_clip.has_gt:
        raise InputError(gt_clip.dir / "gt" / "trajectory.npz", "gt= clip has no ground truth")
    return video, gt_clip


def default_path_file(output: Path) -> Path:
    """Where a stabilizer puts the virtual path beside its output: ``<out stem>.path.npz``."""
    return output.with_name(f"{output.stem}.path.npz")


def evaluate_videos(
    input: str | os.PathLike[str],
    output: str | os.PathLike[str],
    cfg: FeatureConfig | None = None,
    gt: str | os.PathLike[str] | None = None,
    path: str | os.PathLike[str] | None = None,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """All metrics of ``output`` (a stabilized video) against ``input`` (a video or a clip folder); see the
    module docstring. ``path``: the virtual-path ``.npz`` (default: ``<output stem>.path.npz`` when it
    exists). Returns a JSON-ready dict."""
    cfg = cfg or FeatureConfig()
    t0 = time.perf_counter()
    video, gt_clip = resolve_input(input, gt)
    output = Path(output)
    probe_video(output)  # one-line errors for a missing / unreadable output (itself as output is allowed)
    notes: list[str] = []
    if path in (None, "") and default_path_file(output).exists():
        path = default_path_file(output)
        notes.append(f"virtual path: {path}")
    vpath = load_virtual_path(path) if path not in (None, "") else None
    pair_frames = vpath["frames"] if vpath is not None and "frames" in vpath else None
    series = homography_series(video, output, cfg, pair_frames, progress)
    res: dict[str, Any] = {
        "input": str(input),
        "input_video": str(video),
        "output": str(output),
        "gt": str(gt_clip.dir) if gt_clip is not None else None,
        "path": None if path in (None, "") else str(path),
        "frames": {"input": series["n_input"], "output": series["n_output"], "paired": len(series["in_out"])},
        "eval_size": {"input": series["eval_size_input"], "output": series["eval_size_output"]},
        "features": {k: v for k, v in asdict(cfg).items() if k not in ("cache_dir",)},
        "input_features_cached": bool(series["input_cached"]),
    }
    if series["unpaired_output_frames"]:
        notes.append(
            f"{len(series['unpaired_output_frames'])} output frames have no input frame to pair with "
            "(excluded from cropping / distortion)"
        )
    if pair_frames is None and series["n_input"] != series["n_output"]:
        notes.append(f"input has {series['n_input']} frames, output {series['n_output']}: paired by index")
    res.update(paper_metrics(series))
    if gt_clip is not None and vpath is not None:
        if len(vpath["t"]) != series["n_output"]:
            notes.append(f"the path has {len(vpath['t'])} frames, the output {series['n_output']}")
        res["ground_truth"] = ground_truth_metrics(gt_clip, vpath)
        notes.extend(res["ground_truth"].pop("notes"))
    else:
        res["ground_truth"] = None
        if gt_clip is None:
            notes.append("no ground truth (input is not a synthetic clip and no gt=): ground-truth metrics skipped")
        else:
            notes.append(
                "no virtual path (path=<npz with t, q_virtual>, or <output stem>.path.npz): "
                "ground-truth metrics skipped"
            )
    res["notes"] = notes
    res["seconds"] = {
        "input_features": round(series["seconds_input_features"], 3),
        "total": round(time.perf_counter() - t0, 3),
    }
    return res


__all__ = [
    "default_path_file",
    "evaluate_videos",
    "ground_truth_metrics",
    "homography_series",
    "load_virtual_path",
    "paper_metrics",
    "resolve_input",
    "save_virtual_path",
]

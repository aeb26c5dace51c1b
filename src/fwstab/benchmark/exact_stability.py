"""``fwstab benchmark exact-stability``: the paper's stability from the exact homographies of rendered paths,
beside the SIFT one, and the SIFT homographies' per-pair error.

Example::

    fwstab benchmark exact-stability work_dir=outputs/bv20 data=data/synth-v20 \
        'methods=[gyroflow_default,plain3d,model-full,none,intended]'

``work_dir`` is a ``fwstab benchmark`` work folder run on synthetic clips of ``data``: per clip
``videos/<clip>/<method>.mp4`` with its ``.path.npz`` (``model:full`` is stored as ``model-full``). Output frame
``k`` shows the effective virtual camera ``R_k`` (the path file's real and virtual camera moved into the
ground-truth world, :func:`fwstab.metrics.ground_truth.effective_virtual`) through a pinhole ``K`` at the
evaluation width (the source focal length scaled to it; a constant zoom, so only the rotation content is
compared), so the exact homography from output frame ``k`` to ``k + 1`` is ``K R_{k+1}^T R_k K^-1`` (a scene at
infinity: the flights' translation parallax is left out). That series goes through
:func:`fwstab.metrics.scores.stability_score` as the SIFT one does. ``intended`` is a perfect stabilizer (the
intended path itself; exact only, no video). With ``sift=true`` (the default) the rendered video's SIFT
homographies (:func:`fwstab.metrics.evaluate.homography_series`, the ``features`` settings) are scored too, and
per pair the in-plane rotation (deg) and the image centre's displacement (px at the evaluation width) of the SIFT
homography are compared with the exact one's: the RMS error over the valid pairs beside the exact values' RMS
(the signal), and the RMS difference of the two accumulated rotation series after removing a linear trend.
JSON ``{"rows": [{"clip", "method", "exact": {...}, "sift": {...}}], "mean": {...}}`` (``out=``, else
``benchmark_exact_stability.json``).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.benchmark.pathlevel import mean_of, print_table, write_results
from fwstab.benchmark.suite import result_paths
from fwstab.config import to_dataclass
from fwstab.data.cache import clip_dir
from fwstab.data.clip import Clip
from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_normalize, quat_to_matrix
from fwstab.metrics.evaluate import default_path_file, homography_series, load_virtual_path
from fwstab.metrics.features import FeatureConfig, eval_size
from fwstab.metrics.ground_truth import effective_virtual
from fwstab.metrics.scores import stability_score

log = logging.getLogger(__name__)

INTENDED = "intended"


def exact_homographies(clip: Clip, R: np.ndarray, eval_width: int) -> tuple[list[np.ndarray], tuple[int, int]]:
    """``(H_k (N-1) normalised to H[2, 2] = 1, (width, height))``: the homographies between consecutive output
    frames showing the cameras ``R (N, 3, 3)`` (camera-to-world) through the pinhole at ``eval_width``."""
    cam = clip.camera
    w, h = eval_size(cam.width, cam.height, int(eval_width))
    f = cam.fx * w / cam.width
    K = np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f * cam.fy / cam.fx, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
    Ki = np.linalg.inv(K)
    Hs = [K @ R[k + 1].T @ R[k] @ Ki for k in range(len(R) - 1)]
    return [H / H[2, 2] for H in Hs], (w, h)


def pair_motion(H: np.ndarray, size: tuple[int, int]) -> tuple[float, np.ndarray]:
    """``(in-plane rotation deg, centre displacement (2,) px)`` of a homography about the image centre."""
    w, h = size
    C = np.array([[1.0, 0.0, w / 2.0], [0.0, 1.0, h / 2.0], [0.0, 0.0, 1.0]])
    Hc = np.linalg.inv(C) @ np.asarray(H, dtype=np.float64) @ C
    Hc = Hc / Hc[2, 2]
    return float(np.degrees(np.arctan2(Hc[1, 0] - Hc[0, 1], Hc[0, 0] + Hc[1, 1]))), Hc[:2, 2]


def _detrend(x: np.ndarray) -> np.ndarray:
    t = np.arange(len(x))
    return x - np.polyval(np.polyfit(t, x, 1), t)


def _rms(x) -> float:
    x = np.asarray(x, dtype=np.float64)
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def effective_rotations(clip: Clip, path_file: Path | None, t: np.ndarray | None = None) -> np.ndarray:
    """``(N, 3, 3)``: the effective virtual cameras of a saved path (None: the intended path at ``t``)."""
    gt = clip.gt()
    if path_file is None:
        return quat_to_matrix(torch.as_tensor(gt.intended_track().at(t, extrapolate=True))).numpy()
    vp = load_virtual_path(path_file)
    q_true = torch.as_tensor(gt.true_track().at(vp["t"], extrapolate=True))
    qr = quat_normalize(torch.as_tensor(vp["q_real"], dtype=torch.float64))
    qv = quat_normalize(torch.as_tensor(vp["q_virtual"], dtype=torch.float64))
    return quat_to_matrix(effective_virtual(q_true, qr, qv)).numpy()


def compare(exact: list[np.ndarray], sift: list[np.ndarray | None], size: tuple[int, int]) -> dict[str, float]:
    """The SIFT homographies' per-pair error against the exact ones (module docstring)."""
    er, et, sr, st = [], [], [], []
    for He, Hs in zip(exact, sift, strict=False):
        r1, c1 = pair_motion(He, size)
        sr.append(r1)
        st.append(float(np.hypot(*c1)))
        if Hs is None:
            continue
        r0, c0 = pair_motion(Hs, size)
        er.append(r0 - r1)
        et.append(float(np.hypot(*(c0 - c1))))
    rot_e, rot_s = stability_score(exact).rot_series, stability_score(sift).rot_series
    n = min(len(rot_e), len(rot_s))
    return {
        "rot_error_deg": _rms(er),
        "rot_true_deg": _rms(sr),
        "centre_error_px": _rms(et),
        "centre_true_px": _rms(st),
        "rot_noise_deg": _rms(_detrend(rot_s[:n]) - _detrend(rot_e[:n])),
        "failed_pairs": int(sum(H is None for H in sift)),
    }


def _scores(Hs) -> dict[str, float]:
    s = stability_score(Hs)
    return {"stability": float(s.min), "rotation": float(s.rotation), "translation": float(s.translation)}


def benchmark_exact_stability(cfg: DictConfig) -> dict[str, Any]:
    """Exact and SIFT stability of every (clip, method) of the work folder (module docstring)."""
    work, data = Path(str(cfg.work_dir)), Path(str(cfg.data)) if cfg.data else None
    if data is None:
        raise InputError(None, "data=<dataset root> is required (the clips' ground truth)")
    videos = work / "videos"
    if not videos.is_dir():
        raise InputError(videos, "not a fwstab benchmark work folder (no videos/)")
    fcfg = to_dataclass(FeatureConfig, cfg.features, "features")
    rows = []
    for cdir in sorted(p for p in videos.iterdir() if p.is_dir()):
        clip = Clip.load(clip_dir(data, cdir.name))
        if not clip.has_gt:
            raise InputError(clip.dir / "gt", "no ground truth: exact homographies need a synthetic clip")
        t_any = None
        for m in cfg.methods:
            m = str(m)
            if m == INTENDED:
                continue
            video = result_paths(work, cdir, m)[1]
            path_file = default_path_file(video)
            if not video.is_file() or not path_file.is_file():
                continue
            t_any = load_virtual_path(path_file)["t"]
            exact, size = exact_homographies(clip, effective_rotations(clip, path_file), fcfg.eval_width)
            row: dict[str, Any] = {"clip": cdir.name, "method": m, "exact": _scores(exact)}
            if cfg.sift:
                series = homography_series(clip.video_path, video, fcfg)
                sift = [r.H for r in series["consecutive"]]
                row["sift"] = {**_scores(sift), **compare(exact, sift, size)}
            rows.append(row)
            log.info(f"{cdir.name}, {m}: exact {row['exact']['stability']:.3f}")
        if INTENDED in [str(m) for m in cfg.methods] and t_any is not None:
            exact, _ = exact_homographies(clip, effective_rotations(clip, None, t_any), fcfg.eval_width)
            rows.append({"clip": cdir.name, "method": INTENDED, "exact": _scores(exact)})
    if not rows:
        raise InputError(videos, f"no rendered path of {list(cfg.methods)} with its .path.npz")
    methods = list(dict.fromkeys(r["method"] for r in rows))
    mean = {}
    for m in methods:
        mine = [r for r in rows if r["method"] == m]
        mean[m] = {part: mean_of(r[part] for r in mine if part in r) for part in ("exact", "sift") if part in mine[0]}
    result = {"work_dir": str(work), "rows": rows, "mean": mean}
    _print(mean)
    write_results(cfg, "benchmark_exact_stability", result)
    return result


def _print(mean: dict[str, Any]) -> None:
    keys = [("exact", "stability"), ("exact", "rotation"), ("sift", "stability"), ("sift", "rotation")]
    keys += [("sift", "rot_error_deg"), ("sift", "rot_true_deg"), ("sift", "centre_error_px")]
    keys += [("sift", "centre_true_px"), ("sift", "rot_noise_deg")]
    header = ["method", "exact stab", "exact rot", "SIFT stab", "SIFT rot", "rot err deg", "rot true deg"]
    header += ["ctr err px", "ctr true px", "rot noise deg"]
    body = [[m, *(v.get(a, {}).get(b) for a, b in keys)] for m, v in mean.items()]
    print_table("the paper's stability: exact homographies against SIFT (mean over clips)", header, body, digits=3)


main = hydra_app("benchmark_exact_stability")(benchmark_exact_stability)

if __name__ == "__main__":
    main()

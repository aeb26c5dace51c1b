"""Why does the paper's SIFT stability read the model lower than gyroflow_default when the ground truth says it
is better? (issue #12, session 6). Validation clips only.

    PYTHONPATH=src python reports/diagnosis-12/stab_probe.py WORK_DIR DATA OUT_JSON [method ...]

WORK_DIR is a ``fwstab.benchmark`` work dir (``videos/<clip>/<method>.mp4`` + ``.path.npz``) run on DATA's val
clips. Per (clip, method):

- the paper's stability as ``fwstab.metrics`` computes it (accumulated ``P``, translation of the image's
  top-left corner ``|(P02, P12)|``, rotation ``atan2(P10, P00)``), its translation / rotation ratios, the
  failed pairs and the median RANSAC inliers;
- the same ratios with the translation taken at the image centre (``C^-1 P C``: a zoom about the centre
  moves the corner, not the centre), and the accumulated scale ``sqrt(det P[:2,:2])``'s own variation;
- the ground-truth residual (the effective virtual camera relative to the intended path, rad, 3 axes): its
  energy share per frequency band of the deviation (angle) and of its rate;
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch

from fwstab.data import Clip
from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul, quat_normalize
from fwstab.metrics.evaluate import homography_series, load_virtual_path
from fwstab.metrics.features import FeatureConfig
from fwstab.metrics.ground_truth import effective_virtual
from fwstab.metrics.scores import accumulate, low_frequency_ratio

BANDS = [(0.0, 0.5), (0.5, 1.25), (1.25, 5.0), (5.0, 31.0)]


def band_shares(x: np.ndarray, fps: float) -> list[float]:
    """Energy share per band of a (T, k) series (mean removed, all columns summed)."""
    x = x - x.mean(0, keepdims=True)
    e = (np.abs(np.fft.rfft(x, axis=0)) ** 2).sum(1)
    f = np.fft.rfftfreq(len(x), 1.0 / fps)
    e, f = e[1:], f[1:]
    tot = e.sum()
    return [float(e[(f >= a) & (f < b)].sum() / tot) for a, b in BANDS]


def band_rms(x: np.ndarray, fps: float) -> list[float]:
    """RMS (units of x) per band of a (T, k) series."""
    x = x - x.mean(0, keepdims=True)
    X = np.fft.rfft(x, axis=0)
    f = np.fft.rfftfreq(len(x), 1.0 / fps)
    out = []
    for a, b in BANDS:
        Y = np.where(((f >= a) & (f < b) & (f > 0))[:, None], X, 0)
        out.append(float(np.sqrt((np.fft.irfft(Y, n=len(x), axis=0) ** 2).sum(1).mean())))
    return out


def probe(clip_dir: Path, video: Path, cfg: FeatureConfig) -> dict:
    clip = Clip.load(clip_dir)
    s = homography_series(clip.video_path, video, cfg)
    H = [r.H for r in s["consecutive"]]
    inl = [r.inliers for r in s["consecutive"]]
    P = accumulate(H)
    w, h = s["eval_size_output"]
    C = np.array([[1, 0, w / 2], [0, 1, h / 2], [0, 0, 1.0]])
    Pc = np.linalg.inv(C)[None] @ P @ C[None]
    tr = np.hypot(P[:, 0, 2], P[:, 1, 2])
    rot = np.degrees(np.arctan2(P[:, 1, 0], P[:, 0, 0]))
    trc = np.hypot(Pc[:, 0, 2], Pc[:, 1, 2])
    scale = np.sqrt(np.abs(np.linalg.det(P[:, :2, :2])))
    # per-pair (non-accumulated) motion: the paper's text says "motion parameters between adjacent frames"
    Hv = np.array([h_ if h_ is not None else np.eye(3) for h_ in H])
    Hcv = np.linalg.inv(C)[None] @ Hv @ C[None]
    out = {
        "failed": int(sum(h_ is None for h_ in H)),
        "median_inliers": float(np.median(inl)),
        "min_inliers": int(np.min(inl)),
        "st_trans": low_frequency_ratio(tr),
        "st_rot": low_frequency_ratio(rot),
        "st_trans_centre": low_frequency_ratio(trc),
        "scale_range": float(scale.max() - scale.min()),
        "trans_px_range": float(tr.max() - tr.min()),
        "trans_centre_px_range": float(trc.max() - trc.min()),
        "pair_dx_band": band_shares(Hcv[:, :2, 2], 60.0),
    }
    out["stab"] = min(out["st_trans"], out["st_rot"])
    out["stab_centre"] = min(out["st_trans_centre"], out["st_rot"])
    # ground truth residual
    vp = load_virtual_path(video.with_name(video.stem + ".path.npz"))
    gt = clip.gt()
    t = vp["t"]
    fps = 1.0 / float(np.median(np.diff(t)))
    q_true = torch.as_tensor(gt.true_track().at(t, extrapolate=True))
    q_int = torch.as_tensor(gt.intended_track().at(t, extrapolate=True))
    q_eff = effective_virtual(
        q_true, quat_normalize(torch.as_tensor(vp["q_real"])), quat_normalize(torch.as_tensor(vp["q_virtual"]))
    )
    e = quat_log(quat_mul(quat_conj(q_int), q_eff)).numpy()  # rotation vector (axis * angle), rad
    e_deg = np.degrees(e)
    rate = np.diff(e_deg, axis=0) * fps
    out["gt_dev_band_rms_deg"] = band_rms(e_deg, fps)
    out["gt_rate_band_rms_deg_s"] = band_rms(rate, fps)
    out["series"] = {"tr": tr.tolist(), "trc": trc.tolist(), "rot": rot.tolist(), "scale": scale.tolist()}
    out["H"] = [None if h_ is None else np.asarray(h_).tolist() for h_ in H]  # consecutive, raw
    out["H_io"] = [None if r.H is None else np.asarray(r.H).tolist() for r in s["in_out"]]
    out["eval_size"] = [w, h]
    return out


def main() -> None:
    work, data, out_json = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
    methods = sys.argv[4:] or ["gyroflow_default", "plain3d", "model-full"]
    import os

    # FW_RANSAC_PX / FW_EVAL_WIDTH: the feature settings (default: FeatureConfig's, the shipped
    # evaluate's); the input's features stay cached per setting
    kw = {}
    if os.environ.get("FW_RANSAC_PX"):
        kw["ransac_px"] = float(os.environ["FW_RANSAC_PX"])
    if os.environ.get("FW_EVAL_WIDTH"):
        kw["eval_width"] = int(os.environ["FW_EVAL_WIDTH"])
    cfg = FeatureConfig(**kw)
    res = json.loads(out_json.read_text()) if out_json.exists() else {}
    for cdir in sorted((work / "videos").iterdir()):
        for m in methods:
            v = cdir / f"{m}.mp4"
            key = f"{cdir.name}|{m}"
            if not v.exists() or key in res:
                continue
            r = probe(data / "clips" / cdir.name, v, cfg)
            res[key] = r
            print(key, {k: (round(x, 3) if isinstance(x, float) else x) for k, x in r.items()
                        if k not in ("series",) and not isinstance(x, list)}, flush=True)
            out_json.write_text(json.dumps(res))


if __name__ == "__main__":
    main()

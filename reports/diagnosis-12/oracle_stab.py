"""The paper's stability computed from the *true* inter-frame homographies instead of SIFT ones (issue #12,
session 6): what the metric would read if every pair were measured exactly. Validation clips only.

    PYTHONPATH=src python reports/diagnosis-12/oracle_stab.py WORK_DIR DATA PROBE_JSON OUT_JSON [method ...]

Output frame k shows the effective virtual camera ``R_k`` (ground-truth world, ``effective_virtual``) through
the output pinhole ``K`` (the source focal length scaled to the evaluation width; a constant zoom: the
adaptive zoom's slow scale changes are left out, so this isolates the rotation content), so the exact
homography from output frame k to k+1 is ``K R_{k+1}^T R_k K^-1`` (a scene at infinity: the synthetic flights'
translation parallax is ignored). The series then go through fwstab.metrics.scores exactly as the SIFT
ones. PROBE_JSON (stab_probe.py) gives the SIFT series of the same videos, so the script also prints the
RMS of (SIFT rotation series - true rotation series) after removing a linear trend: the measurement noise.
"""
import json
import sys
from pathlib import Path

import numpy as np
import torch

from fwstab.data import Clip
from fwstab.geometry.quaternion import quat_normalize, quat_to_matrix
from fwstab.metrics.evaluate import load_virtual_path
from fwstab.metrics.ground_truth import effective_virtual
from fwstab.metrics.scores import low_frequency_ratio, stability_score


def detrend(x):
    t = np.arange(len(x))
    return x - np.polyval(np.polyfit(t, x, 1), t)


work, data, probe_f, out_json = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]), Path(sys.argv[4])
methods = sys.argv[5:] or ["gyroflow_default", "plain3d", "model-full", "none"]  # "intended": a perfect one
probe = json.loads(probe_f.read_text())
res = {}
for cdir in sorted((work / "videos").iterdir()):
    clip = Clip.load(data / "clips" / cdir.name)
    gt = clip.gt()
    cam = clip.camera
    for m in methods:
        p = cdir / f"{m}.path.npz" if m != "intended" else next(iter(sorted(cdir.glob("*.path.npz"))), cdir / "-")
        if not p.exists():
            continue
        vp = load_virtual_path(p)
        t = vp["t"]
        q_true = torch.as_tensor(gt.true_track().at(t, extrapolate=True))
        q_eff = effective_virtual(q_true, quat_normalize(torch.as_tensor(vp["q_real"])),
                                  quat_normalize(torch.as_tensor(vp["q_virtual"])))
        if m == "intended":  # a perfect stabilizer: the virtual camera is the intended path
            q_eff = torch.as_tensor(gt.intended_track().at(t, extrapolate=True))
        R = quat_to_matrix(q_eff).numpy()
        W = 320.0  # evaluation width (FeatureConfig default)
        Hh = W * cam.height / cam.width
        f = cam.fx * W / cam.width
        K = np.array([[f, 0, (W - 1) / 2], [0, f * cam.fy / cam.fx, (Hh - 1) / 2], [0, 0, 1.0]])
        Ki = np.linalg.inv(K)
        Hs = [K @ R[k + 1].T @ R[k] @ Ki for k in range(len(R) - 1)]
        Hs = [h / h[2, 2] for h in Hs]
        s = stability_score(Hs)
        r = {"stab": s.min, "st_trans": s.translation, "st_rot": s.rotation, "H": [h.tolist() for h in Hs],
             "eval_size": [W, Hh]}
        pr = probe.get(f"{cdir.name}|{m}")
        if pr is not None:
            rot_sift = np.array(pr["series"]["rot"])
            r["rot_noise_deg"] = float(np.sqrt(np.mean((detrend(rot_sift) - detrend(s.rot_series)) ** 2)))
            r["rot_true_detrended_rms_deg"] = float(np.sqrt(np.mean(detrend(s.rot_series) ** 2)))
            r["sift_stab"], r["sift_rot"], r["sift_trans"] = pr["stab"], pr["st_rot"], pr["st_trans"]
        res[f"{cdir.name}|{m}"] = r
out_json.write_text(json.dumps(res, indent=0))
print(f"{'clip':<22} " + " ".join(f"{m[:16]:>34}" for m in methods))
print(f"{'':<22} " + " ".join(f"{'true: stab rot | SIFT: stab rot | noise':>34}" for m in methods))
for c in sorted({k.split('|')[0] for k in res}):
    cells = []
    for m in methods:
        r = res.get(f"{c}|{m}")
        if r is None or "sift_stab" not in r:
            cells.append(f"{'':>34}" if r is None else f"{r['stab']:.3f} {r['st_rot']:.3f} |{'':>22}")
            continue
        cells.append(f"{r['stab']:.3f} {r['st_rot']:.3f} | {r['sift_stab']:.3f} {r['sift_rot']:.3f} | {r['rot_noise_deg']:.3f}")
    print(f"{c:<22} " + " ".join(f"{x:>34}" for x in cells))
for m in methods:
    rs = [v for k, v in res.items() if k.endswith("|" + m) and "sift_stab" in v]
    if not rs:
        rs = [v for k, v in res.items() if k.endswith("|" + m)]
        print(m, "mean true stab %.3f (rot %.3f trans %.3f)" % tuple(np.mean([[r[k] for k in ("stab", "st_rot", "st_trans")] for r in rs], 0)))
    else:
        print(m, "mean true stab %.3f (rot %.3f trans %.3f)  SIFT stab %.3f (rot %.3f trans %.3f)  rot noise %.3f deg, true rot detrended %.3f deg" % tuple(
            np.mean([[r[k] for k in ("stab", "st_rot", "st_trans", "sift_stab", "sift_rot", "sift_trans", "rot_noise_deg", "rot_true_detrended_rms_deg")] for r in rs], 0)))

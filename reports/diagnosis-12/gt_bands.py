"""Per-axis, per-band RMS of the ground-truth residual (effective virtual camera relative to the intended path,
camera frame: x right / pitch, y down / yaw, z forward / roll about the optical axis) of a benchmark work
dir's rendered paths (``videos/<clip>/<method>.path.npz``). No SIFT: cheap.

    PYTHONPATH=src python reports/diagnosis-12/gt_bands.py WORK_DIR DATA OUT_JSON [method ...]

Bands (Hz) on a 4 s clip at 60 fps: 0-0.5, 0.5-1.25 (FFT bins 1..5 of the paper's stability = "low"),
1.25-5, 5-30. Also the intended path's own roll (z) energy in the stability's low bins vs the residual's
z energy above them: the rotation ratio of the paper's stability is roughly
low(intended + residual) / all(intended + residual) on the roll axis.
"""
import json
import sys
from pathlib import Path

import numpy as np
import torch

from fwstab.data import Clip
from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul, quat_normalize
from fwstab.metrics.evaluate import load_virtual_path
from fwstab.metrics.ground_truth import effective_virtual

BANDS = [(0.0, 0.5), (0.5, 1.25), (1.25, 5.0), (5.0, 31.0)]


def band_rms(x, fps):
    x = x - x.mean(0, keepdims=True)
    X = np.fft.rfft(x, axis=0)
    f = np.fft.rfftfreq(len(x), 1.0 / fps)
    out = []
    for a, b in BANDS:
        Y = np.where(((f >= a) & (f < b) & (f > 0))[:, None], X, 0)
        out.append(np.sqrt((np.fft.irfft(Y, n=len(x), axis=0) ** 2).mean(0)).tolist())  # per axis
    return out  # [band][axis]


work, data, out_json = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
methods = sys.argv[4:] or ["gyroflow_default", "plain3d", "model-full", "none"]
res = {}
for cdir in sorted((work / "videos").iterdir()):
    clip = Clip.load(data / "clips" / cdir.name)
    gt = clip.gt()
    for m in methods:
        p = cdir / f"{m}.path.npz"
        if not p.exists():
            continue
        vp = load_virtual_path(p)
        t = vp["t"]
        fps = 1.0 / float(np.median(np.diff(t)))
        q_true = torch.as_tensor(gt.true_track().at(t, extrapolate=True))
        q_int = torch.as_tensor(gt.intended_track().at(t, extrapolate=True))
        q_eff = effective_virtual(q_true, quat_normalize(torch.as_tensor(vp["q_real"])),
                                  quat_normalize(torch.as_tensor(vp["q_virtual"])))
        e = np.degrees(quat_log(quat_mul(quat_conj(q_int), q_eff)).numpy())
        # the intended path's own motion relative to its first frame (camera frame of frame 0)
        w = np.degrees(quat_log(quat_mul(quat_conj(q_int[:1].expand_as(q_int)), q_int)).numpy())
        res[f"{cdir.name}|{m}"] = {"dev_band_rms_deg": band_rms(e, fps),
                                    "rate_band_rms_deg_s": band_rms(np.diff(e, axis=0) * fps, fps),
                                    "intended_band_rms_deg": band_rms(w, fps)}
out_json.write_text(json.dumps(res))
# summary: mean over clips, per method, of residual deviation RMS per band and axis
for m in methods:
    rs = [v for k, v in res.items() if k.endswith("|" + m)]
    if not rs:
        continue
    d = np.mean([r["dev_band_rms_deg"] for r in rs], 0)
    print(f"{m:<18} residual deviation RMS deg, bands {BANDS} x axes (x,y,z):")
    for (a, b), row in zip(BANDS, d):
        print(f"   {a:>4}-{b:<4} Hz  " + "  ".join(f"{v:7.4f}" for v in row))

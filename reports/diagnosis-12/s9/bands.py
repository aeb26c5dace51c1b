"""Session 9 probe: where the ground-truth residual jitter of each path lies, by frequency band (validation only).

    PYTHONPATH=src python reports/diagnosis-12/s9/bands.py DATA [--ckpt NAME=path]

The jitter metric is the RMS of the rate of e_t = log(q_int^-1 q_eff); by Parseval the squared jitter is the sum
of the rate's band powers. Paths: ``lp:<Hz>[:<order>]`` is the shipped ``fwstab.smoothing.lowpass``;
``lowpass:<Hz>[:<order>]`` is ``score.py``'s diagnostic filtfilt (ends pinned to the real camera, the first
version's behaviour); ``plain3d:<s>``; checkpoints with ``--ckpt NAME=path``. Printed: per path its mean
attenuation and, per band, the rate's RMS (deg/s) over the clips.
"""
import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

BANDS = [(0.0, 0.5), (0.5, 1.25), (1.25, 2.5), (2.5, 5.0), (5.0, 31.0)]


def band_rates(rate, fps):
    X = np.fft.rfft(rate - rate.mean(0), axis=0)
    f = np.fft.rfftfreq(len(rate), 1.0 / fps)
    out = []
    for a, b in BANDS:
        Y = np.where(((f >= a) & (f < b))[:, None], X, 0)
        out.append(float(np.sqrt((np.fft.irfft(Y, n=len(rate), axis=0) ** 2).sum(1).mean())))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("data")
    ap.add_argument("--ckpt", action="append", default=[])
    ap.add_argument("--method", action="append", default=[])
    ap.add_argument("--max-input", type=float, default=1e9)
    a = ap.parse_args()
    from score import lowpass_path, real_path  # noqa
    from fwstab.data.dataset import Dataset
    from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul, quat_normalize
    from fwstab.metrics.ground_truth import effective_virtual
    from fwstab.smoothing.base import qmul
    from fwstab.training.windows import prior_path
    from fwstab.methods.model import ModelMethod

    root = Path(a.data)
    ds = Dataset.load(root)
    cache = sorted((root / "cache").glob("prepare-*"))[0]
    models = {n: ModelMethod(p) for n, p in (s.split("=", 1) for s in a.ckpt)}
    acc = {}
    for cid in ds.ids("val"):
        clip = ds.clip(cid)
        t, q_real = real_path(clip, cache)
        fps = 1.0 / float(np.median(np.diff(t)))
        gt = clip.gt()
        q_true = torch.as_tensor(gt.true_track().at(t, extrapolate=True))
        q_int = torch.as_tensor(gt.intended_track().at(t, extrapolate=True))
        qr = torch.as_tensor(q_real, dtype=torch.float64)
        paths = {"none": None}
        for m in ["plain3d", "gyroflow_default"] + a.method:
            if m.startswith("lp:"):
                from fwstab.smoothing.lowpass import lowpass_path as lp2
                f = m.split(":")
                paths[m] = lp2(t, q_real, float(f[1]), int(f[2]) if len(f) > 2 else 2)
            elif m.startswith("lowpass:"):
                f = m.split(":")
                paths[m] = lowpass_path(t, q_real, float(f[1]), int(f[2]) if len(f) > 2 else 2)
            elif m.startswith("plain3d:"):
                paths[m] = prior_path("plain3d", t, q_real, float(m.split(":")[1]))
            else:
                paths[m] = prior_path({"plain3d": "plain3d", "gyroflow_default": "gyroflow"}[m], t, q_real)
        for n, mm in models.items():
            paths[n] = qmul(q_real, mm.corrections(clip))
        jin = None
        for n, qv in paths.items():
            q_eff = q_true if qv is None else effective_virtual(q_true, qr, quat_normalize(torch.as_tensor(qv, dtype=torch.float64)))
            e = quat_log(quat_mul(quat_conj(q_int), q_eff)).numpy()
            rate = np.rad2deg(np.diff(e, axis=0) * fps)
            j = float(np.sqrt((rate ** 2).sum(1).mean()))
            if n == "none":
                jin = j
            if jin > a.max_input:
                break
            acc.setdefault(n, []).append((20 * np.log10(jin / j), band_rates(rate, fps)))
    print(f"clips: {len(acc['none'])}; bands (Hz): {BANDS}")
    print(f"{'path':<22} {'atten dB':>8}  " + "  ".join(f"{a_}-{b}" for a_, b in BANDS) + "   (RMS deg/s per band, mean over clips)")
    for n, rs in acc.items():
        db = np.mean([r[0] for r in rs])
        bands = np.sqrt(np.mean([np.square(r[1]) for r in rs], axis=0))
        print(f"{n:<22} {db:8.2f}  " + "  ".join(f"{b:7.2f}" for b in bands))


if __name__ == "__main__":
    main()

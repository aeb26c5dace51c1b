"""Per-pair measurement error of the SIFT homographies (stab_probe.py) against the exact ones (oracle_stab.py):
per (clip, method) the RMS over valid pairs of the difference in in-plane rotation (deg) and in the image
centre's displacement (px at the evaluation width), the true per-pair RMS of the same quantities (signal),
and the failed pairs. Validation clips only.

    python reports/diagnosis-12/pair_errors.py PROBE_JSON ORACLE_JSON [method ...]
"""
import json
import sys

import numpy as np

probe, oracle = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
methods = sys.argv[3:] or ["gyroflow_default", "plain3d", "model-full"]


def params(H, size):
    w, h = size
    C = np.array([[1, 0, w / 2], [0, 1, h / 2], [0, 0, 1.0]])
    Hc = np.linalg.inv(C) @ np.asarray(H) @ C
    Hc = Hc / Hc[2, 2]
    return np.degrees(np.arctan2(Hc[1, 0] - Hc[0, 1], Hc[0, 0] + Hc[1, 1])), Hc[:2, 2]


tot = {m: [] for m in methods}
print(f"{'clip':<22} " + " ".join(f"{m[:16]:>30}" for m in methods))
print(f"{'':<22} " + " ".join(f"{'rot err/true deg  ctr err/true px':>30}" for m in methods))
for c in sorted({k.split('|')[0] for k in probe}):
    cells = []
    for m in methods:
        k = f"{c}|{m}"
        if k not in probe or k not in oracle:
            cells.append(" " * 30)
            continue
        er, et, sr, st = [], [], [], []
        for Hs, He in zip(probe[k]["H"], oracle[k]["H"]):
            r1, t1 = params(He, oracle[k]["eval_size"])
            sr.append(r1)
            st.append(np.hypot(*t1))
            if Hs is None:
                continue
            r0, t0 = params(Hs, probe[k]["eval_size"])
            er.append(r0 - r1)
            et.append(np.hypot(*(t0 - t1)))
        v = [np.sqrt(np.mean(np.square(er))), np.sqrt(np.mean(np.square(sr))), np.sqrt(np.mean(np.square(et))),
             np.sqrt(np.mean(np.square(st)))]
        tot[m].append(v)
        cells.append(f"{v[0]:6.3f}/{v[1]:6.3f}   {v[2]:6.2f}/{v[3]:6.2f}")
    print(f"{c:<22} " + " ".join(f"{x:>30}" for x in cells))
for m in methods:
    a = np.array(tot[m]).mean(0)
    print(f"{m:<18} mean: rotation error {a[0]:.3f} deg per pair vs true per-pair rotation {a[1]:.3f} deg; "
          f"centre displacement error {a[2]:.2f} px vs true {a[3]:.2f} px")

"""Variants of the paper's stability computed from the stored SIFT homographies of stab_probe.py, against the
exact-homography value of oracle_stab.py (issue #12, session 6; validation clips only).

    python reports/diagnosis-12/stab_variants.py PROBE_JSON ORACLE_JSON [method ...]

- V0 ``fwstab.metrics.scores.stability_score`` as shipped (DIFRINT's accumulation: P not renormalised,
  translation of the top-left corner, a failed pair = identity step);
- V1 V0 with ``P`` divided by ``P22`` after every step (the same projective transform: a homography is
  defined up to scale; without it ``|(P02, P12)|`` is in the arbitrary scale the product drifts to);
- V2 V1 with the translation read at the image centre (``C^-1 P C``): a zoom or an in-plane rotation about
  the centre no longer shows as translation of the corner;
- V3 V1 with a failed pair replaced by the previous valid pair's homography (counted: the motion continues
  instead of stopping);
- V4 V1 + V3.
- V5 accumulated motion *parameters*: per pair the rotation / centre translation of the homography's
  similarity part, summed (a failed pair = no motion); V6 the same, a failed pair = the previous pair's motion;
- V7 the per-pair parameters themselves (velocities, not accumulated).
Each variant is also computed on the exact homographies (exact = the same variant, true motion).
For each: mean per method, mean |V - exact|, correlation with the exact value over (clip, method), and the
number of clips where the model's ordering against gyroflow_default agrees with the exact one.
"""
import json
import sys

import numpy as np

from fwstab.metrics.scores import low_frequency_ratio

probe, oracle = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
methods = sys.argv[3:] or ["gyroflow_default", "plain3d", "model-full"]


def param_series(Hs, size, fill, accumulate=True):
    """Per pair the similarity part about the image centre -- rotation ``atan2(h10 - h01, h00 + h11)`` and
    the translation of the centre (``C^-1 H C`` normalised) -- then summed over pairs (the accumulated motion
    *parameters*, not the product of the matrices); ``accumulate=False``: the per-pair values."""
    w, h = size
    C = np.array([[1, 0, w / 2], [0, 1, h / 2], [0, 0, 1.0]])
    Ci = np.linalg.inv(C)
    last = np.eye(3)
    dt, dr = [], []
    for H in Hs:
        if H is not None:
            last = np.asarray(H)
        Hc = Ci @ (last if (H is not None or fill) else np.eye(3)) @ C
        Hc = Hc / Hc[2, 2]
        dt.append(Hc[:2, 2])
        dr.append(np.degrees(np.arctan2(Hc[1, 0] - Hc[0, 1], Hc[0, 0] + Hc[1, 1])))
    dt, dr = np.array(dt), np.array(dr)
    if accumulate:
        T = np.cumsum(dt, 0)
        return np.hypot(T[:, 0], T[:, 1]), np.cumsum(dr)
    return np.hypot(dt[:, 0], dt[:, 1]), dr


def stab_params(Hs, size, fill, accumulate=True):
    tr, rot = param_series(Hs, size, fill, accumulate)
    return min(low_frequency_ratio(tr), low_frequency_ratio(rot))


def stab(Hs, size, renorm, centre, fill):
    w, h = size
    C = np.array([[1, 0, w / 2], [0, 1, h / 2], [0, 0, 1.0]])
    Ci = np.linalg.inv(C)
    P, last = np.eye(3), np.eye(3)
    tr, rot = [], []
    for H in Hs:
        if H is not None:
            H = np.asarray(H)
            last = H
        elif fill:
            H = last
        if H is not None:
            P = P @ H
            if renorm:
                P = P / P[2, 2]
        Q = Ci @ P @ C if centre else P
        if centre and renorm:
            Q = Q / Q[2, 2]
        tr.append(np.hypot(Q[0, 2], Q[1, 2]))
        rot.append(np.degrees(np.arctan2(Q[1, 0], Q[0, 0])))
    return min(low_frequency_ratio(np.array(tr)), low_frequency_ratio(np.array(rot)))


V = {"V0": (0, 0, 0), "V1": (1, 0, 0), "V2": (1, 1, 0), "V3": (1, 0, 1), "V4": (1, 1, 1),
     "V5": ("p", 0, 0), "V6": ("p", 1, 0), "V7": ("d", 0, 0)}


def variant(name, Hs, size):
    rn, ce, fi = V[name]
    if rn == "p":  # V5: accumulated parameters, failed = no motion; V6: failed = previous pair's motion
        return stab_params(Hs, size, fill=bool(ce))
    if rn == "d":  # V7: per-pair parameters (velocities), not accumulated
        return stab_params(Hs, size, fill=False, accumulate=False)
    return stab(Hs, size, rn, ce, fi)
clips = sorted({k.split("|")[0] for k in probe})
out = {}
for name in V:
    vals, ex = {}, {}
    for c in clips:
        for m in methods:
            k = f"{c}|{m}"
            if k in probe and k in oracle and "H" in probe[k]:
                vals[k] = variant(name, probe[k]["H"], probe[k]["eval_size"])
                ex[k] = variant(name, oracle[k]["H"], oracle[k]["eval_size"])
    ks = sorted(vals)
    a, b = np.array([vals[k] for k in ks]), np.array([ex[k] for k in ks])
    agree = 0
    n = 0
    for c in clips:
        A, B = f"{c}|model-full", f"{c}|gyroflow_default"
        if A in vals and B in vals:
            n += 1
            agree += np.sign(vals[A] - vals[B]) == np.sign(ex[A] - ex[B])
    means = {m: float(np.mean([vals[k] for k in ks if k.endswith("|" + m)])) for m in methods}
    out[name] = {"means": means, "mae": float(np.abs(a - b).mean()), "corr": float(np.corrcoef(a, b)[0, 1]),
                 "order_agree": f"{agree}/{n}"}
    print(name, " ".join(f"{m}={v:.3f}" for m, v in means.items()),
          f"| mean |V-exact| {out[name]['mae']:.3f}, corr {out[name]['corr']:.2f}, model-vs-gyroflow order as exact on {agree}/{n} clips")
    exm = {m: float(np.mean([ex[k] for k in ks if k.endswith("|" + m)])) for m in methods}
    out[name]["exact_means"] = exm
    print("   exact:", " ".join(f"{m}={v:.3f}" for m, v in exm.items()))

"""Session c rows against the references on the validation sets (ground truth, score.py outputs): mean
attenuation on data/synth-v20, gen/synth-vt (when scored), the calm clips of both (input jitter < 200 deg/s),
and the difference of each to gyroflow_default and to a baseline row (default: the shipped weights).

    python reports/diagnosis-12/table_c.py [--base ROW] [row ...]
"""
import json
import sys
from pathlib import Path

import numpy as np

args = sys.argv[1:]
base = "shipped"
if args[:1] == ["--base"]:
    base, args = args[1], args[2:]
sets = {"v20": "synth-v20", "vt": "synth-vt"}
refs = {k: json.load(open(f"outputs/score_{n}_ref.json")) for k, n in sets.items() if Path(f"outputs/score_{n}_ref.json").exists()}
rows = ["gyroflow_default", "plain3d", "shipped", *args]


def clips(name, k):
    if name in refs[k]:
        return refs[k][name]["clips"]
    f = Path(f"outputs/train/{name}/score_{sets[k]}.json")
    return json.load(open(f))[name]["clips"] if f.exists() else None


def per_clip(name):
    out = {}
    for k in refs:
        cs = clips(name, k)
        if cs is not None:
            out.update({(k, c["clip"]): (c["attenuation_db"], c["input_jitter_deg_s"]) for c in cs})
    return out


g, b = per_clip("gyroflow_default"), per_clip(base)
print(f"base = {base}; calm = input jitter < 200 deg/s")
print(f"{'row':<22} {'v20':>6} {'vt':>6} {'calm':>6} (n) | vs gyroflow: {'v20':>5} {'vt':>5} {'calm':>5} | vs base: {'v20':>5} {'vt':>5} {'calm':>5}")
for name in rows:
    p = per_clip(name)
    def m(sel, ref=None):
        ks = [key for key in p if sel(key)]
        if not ks:
            return float("nan")
        return float(np.mean([p[key][0] - (ref[key][0] if ref else 0.0) for key in ks]))
    v20, vt = (lambda key: key[0] == "v20"), (lambda key: key[0] == "vt")
    calm = lambda key: p[key][1] < 200
    n = sum(calm(key) for key in p)
    print(f"{name:<22} {m(v20):6.2f} {m(vt):6.2f} {m(calm):6.2f} ({n:2d}) |              {m(v20, g):5.2f} {m(vt, g):5.2f} {m(calm, g):5.2f} |"
          f"          {m(v20, b):5.2f} {m(vt, b):5.2f} {m(calm, b):5.2f}")

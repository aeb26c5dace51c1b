"""Session 6 rows against the references on the validation sets (ground truth, score.py outputs):
mean attenuation on data/synth-v20 (20 clips), gen/synth-vt (10 clips, the benchmark's 640x360 settings, seed
300), both together, and the clips of both with input jitter < 200 deg/s (the test split's level: 136 deg/s),
each also as the difference to gyroflow_default.

    python reports/diagnosis-12/table_s6.py [row ...]
"""
import json
import sys
from pathlib import Path

import numpy as np

sets = {"v20": "synth-v20", "vt": "synth-vt"}
refs = {k: json.load(open(f"outputs/score_{k}_ref.json")) for k in sets}
rows = {"gyroflow_default": None, "plain3d": None, "shipped": None}
for r in sys.argv[1:]:
    rows[r] = r


def clips(name, k):
    if rows[name] is None:
        return refs[k][name]["clips"]
    return json.load(open(f"outputs/train/{name}/score_{sets[k]}.json"))[name]["clips"]


print(f"{'row':<28} {'v20':>6} {'vt':>6} {'all30':>6} {'lowjit':>6} | d vs gyroflow: {'v20':>5} {'vt':>5} {'all':>5} {'low':>5}")
g = {k: {c["clip"]: c for c in clips("gyroflow_default", k)} for k in sets}
for name in rows:
    vals, dv, low, dlow = {}, {}, [], []
    for k in sets:
        cs = clips(name, k)
        vals[k] = [c["attenuation_db"] for c in cs]
        dv[k] = [c["attenuation_db"] - g[k][c["clip"]]["attenuation_db"] for c in cs]
        for c in cs:
            if c["input_jitter_deg_s"] < 200:
                low.append(c["attenuation_db"])
                dlow.append(c["attenuation_db"] - g[k][c["clip"]]["attenuation_db"])
    allv = vals["v20"] + vals["vt"]
    alld = dv["v20"] + dv["vt"]
    print(f"{name:<28} {np.mean(vals['v20']):6.2f} {np.mean(vals['vt']):6.2f} {np.mean(allv):6.2f} {np.mean(low):6.2f} |"
          f"                {np.mean(dv['v20']):5.2f} {np.mean(dv['vt']):5.2f} {np.mean(alld):5.2f} {np.mean(dlow):5.2f}  (low n={len(low)})")

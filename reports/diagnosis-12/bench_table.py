"""Per-clip table of a fwstab.benchmark work dir's results (stability, its failed pairs, GT attenuation).

    python reports/diagnosis-12/bench_table.py WORK_DIR [method ...]
"""
import json
import sys
from pathlib import Path

import numpy as np

work = Path(sys.argv[1])
methods = sys.argv[2:] or ["gyroflow_default", "plain3d", "model-full"]
rows = {}
print(f"{'clip':<22} {'in jit':>6} " + " ".join(f"{m[:10]:>24}" for m in methods))
print(f"{'':<22} {'deg/s':>6} " + " ".join(f"{'stab  fail  dB  crop':>24}" for m in methods))
for cdir in sorted((work / "results").iterdir()):
    line, jit = [], None
    for m in methods:
        f = cdir / f"{m}.json"
        if not f.exists():
            line.append(" " * 24)
            continue
        r = json.loads(f.read_text())["metrics"]
        jit = r["input_jitter_deg_s"]
        rows.setdefault(m, []).append(r)
        line.append(f"{r['stability']:6.3f} {r['failed_pairs']:4.0f} {r['attenuation_db']:5.1f} {r['cropping']:5.3f}")
    print(f"{cdir.name:<22} {jit:6.0f} " + " ".join(f"{x:>24}" for x in line))
for m, rs in rows.items():
    k = ("stability", "stability_mean", "distortion", "cropping", "failed_pairs", "attenuation_db", "input_jitter_deg_s")
    print(m, {x: round(float(np.mean([r[x] for r in rs])), 3) for x in k}, "n", len(rs))

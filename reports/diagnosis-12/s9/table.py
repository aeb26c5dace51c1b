"""Session 9 table: v20 (20 validation flights) and its calm subset (input jitter < 200 deg/s, 8 flights),
mean ground-truth attenuation per row, and the differences against the shipped weights and gyroflow_default.

    python reports/diagnosis-12/s9/table.py REFS_JSON ROW_JSON ...   (score.py --json outputs)
"""
import json
import sys
from pathlib import Path

import numpy as np

rows = {}
for f in sys.argv[1:]:
    rows.update(json.loads(Path(f).read_text()))
clips = [c["clip"] for c in rows["gyroflow_default"]["clips"]]
calm = {c["clip"] for c in rows["gyroflow_default"]["clips"] if c["input_jitter_deg_s"] < 200}


def db(name, subset=None):
    return float(np.mean([c["attenuation_db"] for c in rows[name]["clips"] if subset is None or c["clip"] in subset]))


print(f"clips {len(clips)}, calm {len(calm)}")
print("| row | v20 dB | calm dB | Δ v20 / calm vs shipped | Δ v20 / calm vs gyroflow_default | beats shipped (clips) |")
print("|---|---|---|---|---|---|")
for name in rows:
    a, c = db(name), db(name, calm)
    ds = (a - db("shipped"), c - db("shipped", calm))
    dg = (a - db("gyroflow_default"), c - db("gyroflow_default", calm))
    wins = sum(x["attenuation_db"] > y["attenuation_db"] for x, y in zip(rows[name]["clips"], rows["shipped"]["clips"]))
    print(f"| {name} | {a:.2f} | {c:.2f} | {ds[0]:+.2f} / {ds[1]:+.2f} | {dg[0]:+.2f} / {dg[1]:+.2f} | {wins}/20 |")

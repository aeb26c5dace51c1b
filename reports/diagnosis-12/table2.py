"""Part-2 table: clip-level val5 ground truth per row (outputs/train/<row>/clip_val5.json, else the committed
rows_val5_part2.json) and references (refs_val5_part2.json).

    python reports/diagnosis-12/table2.py reports/diagnosis-12/rows_part2.txt reports/diagnosis-12/refs_val5_part2.json
"""
import json
import sys
from pathlib import Path

rows = [l.split("|", 1) for l in Path(sys.argv[1]).read_text().splitlines() if l.strip() and not l.startswith("#")]
refs = json.loads(Path(sys.argv[2]).read_text()) if len(sys.argv) > 2 else {}
clips = ["architecture", "sky", "open_space", "pan", "roll"]
print("| row | val5 atten dB | val5 jitter deg/s | val5 dev deg | " + " | ".join(clips) + " | train s | change |")
print("|---|---|---|---|" + "---|" * len(clips) + "---|---|")
for name, change in rows:
    name = name.strip()
    if name.startswith("ref:"):
        d = refs[name[4:]]
        m, cs, wall = d["mean"], d["clips"], ""
    else:
        f = Path(f"outputs/train/{name}/clip_val5.json")
        if f.exists():
            d = json.loads(f.read_text())
            d = d[next(iter(d))]
            w = Path(f"outputs/train/{name}/wall_s.txt")
            wall = w.read_text().strip() if w.exists() else ""
        else:
            saved = json.loads((Path(__file__).parent / "rows_val5_part2.json").read_text())
            if name not in saved:
                continue
            d = saved[name]
            wall = str(d.get("train_s", ""))
        m, cs = d["mean"], d["clips"]
    per = " | ".join(f"{c['attenuation_db']:.1f}" for c in cs)
    print(f"| {name} | **{m['attenuation_db']:.2f}** | {m['jitter_deg_s']:.2f} | {m['deviation_deg']:.2f} | {per} | {wall} | {change.strip()} |")

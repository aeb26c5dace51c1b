"""Per-clip rows of benchmark results.json files: python reports/optimal-16/per_clip.py <results.json>..."""

import json
import sys

for f in sys.argv[1:]:
    print(f"## {f}")
    for run in json.load(open(f))["runs"]:
        m = run.get("metrics") or {}
        notes = "; ".join(n for n in (run.get("notes") or []) if "zoom" in n)
        print(
            f"{run['clip']:22s} {run['method']:18s} atten {m.get('attenuation_db', float('nan')):6.2f} dB "
            f"crop {m.get('cropping', float('nan')):.3f} stab {m.get('stability', float('nan')):.3f} "
            f"dist {m.get('distortion', float('nan')):.3f} {notes[:160]}"
        )

"""Join stab_probe.py's and gt_bands.py's outputs: per clip, the stability's translation / rotation ratios of
each method beside the ground-truth residual's roll-axis (z) and pitch/yaw (x, y) RMS above the stability's
low bins (> 1.25 Hz), and the correlation over clips of (model - gyroflow) differences.

    python reports/diagnosis-12/stab_join.py PROBE_JSON GTBANDS_JSON [A=model-full] [B=gyroflow_default]
"""
import json
import sys

import numpy as np

probe, bands = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
A = sys.argv[3] if len(sys.argv) > 3 else "model-full"
B = sys.argv[4] if len(sys.argv) > 4 else "gyroflow_default"


def hi(r, axes):  # RMS deg of the residual deviation above 1.25 Hz on the given axes
    d = np.array(r["dev_band_rms_deg"])  # [band][axis]
    return float(np.sqrt((d[2:, axes] ** 2).sum(0).sum()))


def low_int_z(r):  # intended roll RMS in the low bins (0.25-1.25 Hz)
    d = np.array(r["intended_band_rms_deg"])
    return float(np.sqrt((d[:2, 2] ** 2).sum()))


clips = sorted({k.split("|")[0] for k in probe})
print(f"{'clip':<22} {'int z lo':>8} | {A[:10]:>10}: {'tr':>5} {'rot':>5} {'zhi':>5} {'xyhi':>5} {'fail':>4} |"
      f" {B[:10]:>10}: {'tr':>5} {'rot':>5} {'zhi':>5} {'xyhi':>5} {'fail':>4}")
D = []
for c in clips:
    a, b = probe.get(f"{c}|{A}"), probe.get(f"{c}|{B}")
    ga, gb = bands.get(f"{c}|{A}"), bands.get(f"{c}|{B}")
    if not (a and b and ga and gb):
        continue
    row = [a["st_trans"], a["st_rot"], hi(ga, [2]), hi(ga, [0, 1]), a["failed"],
           b["st_trans"], b["st_rot"], hi(gb, [2]), hi(gb, [0, 1]), b["failed"]]
    D.append([a["stab"] - b["stab"], a["st_rot"] - b["st_rot"], a["st_trans"] - b["st_trans"],
              row[2] - row[7], row[3] - row[8]])
    print(f"{c:<22} {low_int_z(ga):8.3f} | {'':>10}  {row[0]:5.3f} {row[1]:5.3f} {row[2]:5.3f} {row[3]:5.3f} {row[4]:4d} |"
          f" {'':>10}  {row[5]:5.3f} {row[6]:5.3f} {row[7]:5.3f} {row[8]:5.3f} {row[9]:4d}")
D = np.array(D)
print("n", len(D), "mean d(stab) %.3f d(rot) %.3f d(trans) %.3f d(zhi) %.3f d(xyhi) %.3f" % tuple(D.mean(0)))
print("corr over clips: d(rot ratio) vs d(z>1.25Hz) %.2f;  d(trans ratio) vs d(xy>1.25Hz) %.2f" % (
    np.corrcoef(D[:, 1], D[:, 3])[0, 1], np.corrcoef(D[:, 2], D[:, 4])[0, 1]))
print("clips where the rotation ratio decides (rot < trans):", A, sum(probe[f'{c}|{A}']['st_rot'] < probe[f'{c}|{A}']['st_trans'] for c in clips),
      B, sum(probe[f'{c}|{B}']['st_rot'] < probe[f'{c}|{B}']['st_trans'] for c in clips), "of", len(clips))

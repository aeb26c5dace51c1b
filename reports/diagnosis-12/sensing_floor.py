"""The sensing floor of the ground-truth jitter (issue #12, session 6): the residual jitter a *perfect*
smoother would still leave because the method's real path (gyro-integrated middle row, cached sync offset
applied, what score.py and method=model use) is not the true camera.

    PYTHONPATH=src python reports/diagnosis-12/sensing_floor.py DATA [SCORE_JSON] [OUT_JSON]
    FW_TRUE_SYNC=1 ...: the same with the clip's true time offset (gt/info.yaml) instead of the cached
    estimate: what is left is the gyro's own noise / bias (and the path interpolation)

The effective virtual camera is ``q_true ⊗ q_real^-1 ⊗ q_virtual`` (ground_truth.effective_virtual); the best
any method can choose without the truth is ``q_virtual = q_int`` expressed in its own frame, so the floor is
the jitter of ``q_true ⊗ q_real^-1 ⊗ q_int`` against ``q_int`` (after removing the best constant rotation
between q_real's and the truth's world frames: a constant does not change a rate). Per clip: input jitter,
floor (deg/s), the attenuation ceiling it implies, the attenuation of each path in SCORE_JSON beside it, and
the sync offset used against the synthetic clip's true offset.
"""
import json
import os
import sys
from pathlib import Path

import numpy as np
import torch
import yaml

from fwstab.data.dataset import Dataset
from fwstab.geometry.quaternion import quat_conj, quat_mul, quat_normalize
from fwstab.metrics.evaluate import _qmean
from fwstab.metrics.ground_truth import attenuation_db, jitter_deg_s
from fwstab.motion.prepare import PreparedClip
from fwstab.training.windows import ClipWindows, WindowConfig

root = Path(sys.argv[1])
score = json.load(open(sys.argv[2])) if len(sys.argv) > 2 else {}
ds = Dataset.load(root)
cache = sorted((root / "cache").glob("prepare-*"))[0]
rows = []
for cid in ds.ids("val"):
    clip = ds.clip(cid)
    pc = PreparedClip(cache / cid)
    if os.environ.get("FW_TRUE_SYNC"):
        true_off = float(yaml.safe_load((clip.dir / "gt" / "info.yaml").read_text())["time_offset_s"])
        est = pc.sync()

        class _TrueSync:  # the prepared clip with its sync offset replaced by the truth
            def __getattr__(self, k, pc=pc):
                return getattr(pc, k)

            def sync(self, est=est, o=true_off):
                return {**est, "offset": o}

        pc = _TrueSync()
    cw = ClipWindows(clip, pc, WindowConfig())
    mid = cw.cfg.rows // 2
    q_real = torch.as_tensor(cw.q_rows[:, mid], dtype=torch.float64)
    ft = clip.frame_times().t_start
    t = ft + (np.linspace(0, clip.camera.height - 1, cw.cfg.rows)[mid]) / clip.camera.height * clip.meta.readout
    gt = clip.gt()
    q_true = torch.as_tensor(gt.true_track().at(t, extrapolate=True))
    q_int = torch.as_tensor(gt.intended_track().at(t, extrapolate=True))
    fps = 1.0 / float(np.median(np.diff(t)))
    E = quat_mul(q_true, quat_conj(quat_normalize(q_real)))  # sensing error (world-frame offset + errors)
    A = _qmean(E)
    q_floor = quat_mul(quat_mul(E, quat_conj(A).expand_as(E)), q_int)
    j_in = float(jitter_deg_s(q_true, q_int, fps))
    j_fl = float(jitter_deg_s(q_floor, q_int, fps))
    att = {name: next(r["attenuation_db"] for r in v["clips"] if r["clip"] == cid) for name, v in score.items()}
    rows.append((cid, j_in, j_fl, float(attenuation_db(torch.tensor(j_in), torch.tensor(j_fl))), att))
print(f"{'clip':<22} {'in':>6} {'floor':>6} {'ceil dB':>7}  " + " ".join(f"{n[:10]:>10}" for n in score))
for cid, a, b, c, att in rows:
    print(f"{cid:<22} {a:6.1f} {b:6.2f} {c:7.1f}  " + " ".join(f"{att[n]:10.1f}" for n in score))
if len(sys.argv) > 3:
    Path(sys.argv[3]).write_text(json.dumps({cid: {"input": a, "floor": b, "ceiling_db": c, **att} for cid, a, b, c, att in rows}))
r = np.array([[a, b, c] for _, a, b, c, _ in rows])
print("mean", " ".join(f"{x:.2f}" for x in r.mean(0)), " ".join(f"{np.mean([x[4][n] for x in rows]):.2f}" for n in score))

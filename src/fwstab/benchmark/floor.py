"""``fwstab benchmark floor``: the sensing floor, the residual jitter a perfect smoother would still leave.

Examples::

    fwstab benchmark floor data=data/synth-v20 'checkpoints={full: src/fwstab/weights/full.ckpt}'
    fwstab benchmark floor data=data/synth-v20 'methods=[gyroflow_default,lowpass]' sync=truth

A method smooths its real path (the gyro integrated at the frames' mid rows with the offset of ``sync``) and the
warp maps that path's world onto the true camera: the effective virtual camera is ``q_true ⊗ q_real^-1 ⊗ q_v``
(:func:`fwstab.metrics.ground_truth.effective_virtual`). The best any method can choose without the truth is the
intended path expressed in its own frame, ``q_v = A^-1 ⊗ q_int`` with ``A`` the best constant rotation between the
two worlds (the mean of ``E = q_true ⊗ q_real^-1``: a constant does not change a rate). So the floor is the jitter
of ``E ⊗ A^-1 ⊗ q_int`` against ``q_int`` (deg/s), and ``20 log10(input / floor)`` the attenuation ceiling it
implies. With ``sync=prepared`` (the default, the estimate the methods use) it is mostly the sync error; with
``sync=truth`` what is left is the gyro's own noise and bias, and the interpolation.

Per clip: the input jitter, the floor, the ceiling, the sync offset used against the clip's true one (ms), and the
attenuation of each row beside it; the rows, the clips and the planning are ``fwstab benchmark paths``' (the same
options; no rows without ``methods``, ``checkpoints`` or ``method=``). JSON ``{"sync", "clips": [{"clip",
"input_jitter_deg_s", "floor_deg_s", "ceiling_db", "sync_error_ms", "paths": {row: dB}}], "mean"}``
(``out=``, else ``benchmark_floor.json``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.benchmark.pathlevel import (
    calm_clips,
    clip_source,
    mean_of,
    path_options,
    print_table,
    quiet,
    select_clips,
    spec_method,
    truth_at,
    write_results,
)
from fwstab.benchmark.paths import score_rows
from fwstab.data.clip import Clip
from fwstab.geometry.quaternion import quat_conj, quat_mean, quat_mul, quat_normalize
from fwstab.metrics.ground_truth import attenuation_db, jitter_deg_s
from fwstab.stabilize.api import plan_context, synced_source


def sensing_floor(clip: Clip, t: np.ndarray, q_real: np.ndarray) -> tuple[float, float]:
    """``(input jitter, floor)`` deg/s for the real path ``q_real (N, 4)`` at the mid-row times ``t``."""
    q_true, q_int, fps = truth_at(clip, t)
    E = quat_mul(q_true, quat_conj(quat_normalize(torch.as_tensor(np.asarray(q_real, dtype=np.float64)))))
    A = quat_mean(E)
    q_floor = quat_mul(quat_mul(E, quat_conj(A).expand_as(E)), q_int)
    return float(jitter_deg_s(q_true, q_int, fps)), float(jitter_deg_s(q_floor, q_int, fps))


def benchmark_floor(cfg: DictConfig) -> dict[str, Any]:
    """Per clip: the floor, its ceiling and the rows' attenuation beside it (module docstring)."""
    opts = path_options(cfg)
    given = cfg.methods is not None or cfg.checkpoints or cfg.get("method") is not None
    rows = score_rows(cfg)["paths"] if given else {}
    clips, skipped = calm_clips(select_clips(cfg), cfg.max_input_jitter)
    per = []
    with quiet("fwstab.stabilize", "fwstab.methods"):
        for clip in clips:
            src = clip_source(clip, str(cfg.sync))
            synced, frames = synced_source(src, spec_method("none"), opts, [])
            real = plan_context(synced, frames, opts).real_path()
            j_in, j_floor = sensing_floor(clip, real.t, real.q_mid)
            att = {
                n: next(r.get("attenuation_db") for r in p["clips"] if r["clip"] == clip.id) for n, p in rows.items()
            }
            per.append({
                "clip": clip.id,
                "input_jitter_deg_s": j_in,
                "floor_deg_s": j_floor,
                "ceiling_db": float(attenuation_db(torch.tensor(j_in), torch.tensor(j_floor))),
                "sync_error_ms": 1e3 * (float(synced.time_offset) - float(clip.gt().time_offset)),
                "paths": att,
            })  # fmt: skip
    mean = mean_of(per)
    ran = {n: [r["paths"][n] for r in per if r["paths"][n] is not None] for n in rows}
    mean["paths"] = {n: float(np.mean(v)) if v else None for n, v in ran.items()}
    result = {"sync": str(cfg.sync), "clips": per, "skipped": skipped, "mean": mean}
    keys = ("input_jitter_deg_s", "floor_deg_s", "ceiling_db", "sync_error_ms")
    header = ["clip", "input deg/s", "floor deg/s", "ceiling dB", "sync error ms", *(f"{n} dB" for n in rows)]
    body = [[r["clip"], *(r[k] for k in keys), *r["paths"].values()] for r in per]
    body.append(["mean", *(mean[k] for k in keys), *mean["paths"].values()])
    print_table(f"the sensing floor (sync={cfg.sync})", header, body)
    write_results(cfg, "benchmark_floor", result)
    return result


main = hydra_app("benchmark_floor")(benchmark_floor)

if __name__ == "__main__":
    main()

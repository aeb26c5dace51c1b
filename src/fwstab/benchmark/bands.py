"""``fwstab benchmark bands``: where each path's residual jitter lies, by frequency band; no video is rendered.

Examples::

    fwstab benchmark bands data=data/synth-v20 'methods=[gyroflow_default,plain3d,lowpass]' max_input_jitter=200
    fwstab benchmark bands data=data/synth-v5 'checkpoints={full: src/fwstab/weights/full.ckpt}' 'bands=[1, 5]'

The rows, the clips, the sync and the planning are ``fwstab benchmark paths``' (:mod:`fwstab.benchmark.paths`, the
same options). The residual jitter is the RMS over frames and axes of the rate ``ω_t`` of ``e_t = log(q_int_t^-1 ⊗
q_eff_t)`` (the effective virtual camera against the intended path, deg/s). Split by the band edges ``bands`` (Hz;
the first band starts at 0 and holds the rate's mean, the last reaches the Nyquist frequency), each band's part is
the inverse FFT of the rate's spectrum inside it (:func:`band_rms`); the parts are orthogonal, so by Parseval the
squared band RMS values sum to the squared jitter. Per row: the mean attenuation and jitter over the clips, and
per band the RMS over the clips (``sqrt(mean of squares)``: their squares still sum to the mean squared jitter).
JSON: ``fwstab benchmark paths``' with ``bands`` (deg/s per band) on each clip and ``band_rms`` on each row
(``out=``, else ``benchmark_bands.json``).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise
from typing import Any

import numpy as np
from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.benchmark.pathlevel import Planned, effective_path, plan_scores, print_table, write_results
from fwstab.benchmark.paths import row_count, score_rows
from fwstab.data.clip import Clip
from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul


def band_edges(edges: Sequence[float]) -> list[tuple[float, float]]:
    """``[(0, e_1), (e_1, e_2), ..., (e_k, inf)]`` from the increasing positive edges ``e``."""
    e = [float(x) for x in edges]
    if not e or any(x <= 0 for x in e) or any(b <= a for a, b in pairwise(e)):
        raise InputError(None, f"bands must be increasing positive band edges in Hz, got {list(edges)}")
    return list(zip([0.0, *e], [*e, float("inf")], strict=True))


def band_rms(rate: np.ndarray, fps: float, bands: Sequence[tuple[float, float]]) -> list[float]:
    """The RMS (over samples, summed over the axes) of the part of ``rate (T, k)`` in each band ``[lo, hi)`` Hz:
    the inverse FFT of its spectrum there (the mean in the band that holds 0 Hz)."""
    X = np.fft.rfft(rate, axis=0)
    f = np.fft.rfftfreq(len(rate), 1.0 / fps)
    out = []
    for lo, hi in bands:
        Y = np.where(((f >= lo) & (f < hi))[:, None], X, 0)
        out.append(float(np.sqrt((np.fft.irfft(Y, n=len(rate), axis=0) ** 2).sum(1).mean())))
    return out


def residual_rate(clip: Clip, planned: Planned) -> tuple[np.ndarray, float]:
    """``(ω (N-1, 3) deg/s, fps)``: the rate of the planned path's residual against the intended path."""
    plan = planned.fit.plan
    q_eff, q_int, fps = effective_path(clip, plan.t, plan.plot_real, plan.plot_virtual)
    e = quat_log(quat_mul(quat_conj(q_int), q_eff)).numpy()
    return np.rad2deg(np.diff(e, axis=0) * fps), fps


def benchmark_bands(cfg: DictConfig) -> dict[str, Any]:
    """Per row and band, the residual rate's RMS (module docstring)."""
    bands = band_edges(cfg.bands)

    def score(clip: Clip, planned: Planned) -> dict[str, Any]:
        rate, fps = residual_rate(clip, planned)
        return {**plan_scores(clip, planned), "bands": band_rms(rate, fps, bands)}

    result = score_rows(cfg, score)
    result["bands_hz"] = [[lo, None if np.isinf(hi) else hi] for lo, hi in bands]
    for p in result["paths"].values():
        got = [r["bands"] for r in p["clips"] if "error" not in r]
        p["band_rms"] = np.sqrt(np.mean(np.square(got), axis=0)).tolist() if got else None
    names = [f"{lo:g}-{hi:g} Hz" if np.isfinite(hi) else f">= {lo:g} Hz" for lo, hi in bands]
    body = [
        [name, row_count(p), p["mean"].get("attenuation_db"), p["mean"].get("jitter_deg_s"), *(p["band_rms"] or [])]
        for name, p in result["paths"].items()
    ]
    title = f"residual rate RMS deg/s per band, over {len(result['clips'])} clips (sync={result['sync']})"
    print_table(title, ["path", "clips", "atten dB", "jitter deg/s", *names], body)
    write_results(cfg, "benchmark_bands", result)
    return result


main = hydra_app("benchmark_bands")(benchmark_bands)

if __name__ == "__main__":
    main()

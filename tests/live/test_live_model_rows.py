"""The live model's kept per-window head inputs (:mod:`fwstab.live.model_rows`) on a constructed stream fed to the
shipped online network frame by frame: the rows it keeps and computes equal the network's own
``head_inputs`` over each window, and its corrections those of the per-window reference (``_window_at``) and of
the network re-run over the window (``_window``)."""

from __future__ import annotations

import av
import cv2
import numpy as np
import pytest
import torch

from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO
from fwstab.geometry.rotations import qexp
from fwstab.live.model import ModelPath
from fwstab.training.checkpoint import load_network
from fwstab.weights import ONLINE_NAME, shipped_checkpoint

FPS, N = 60.0, 80  # the shipped network's windows: 32 steps, stride 16; 80 frames hold several


class _Track:
    """A smooth rotation and its IMU, as :class:`~fwstab.live.track.LiveTrack` answers."""

    @staticmethod
    def _r(t: np.ndarray) -> np.ndarray:
        return np.stack([0.05 * np.sin(2.0 * t), 0.3 * t + 0.01 * np.sin(40.0 * t), 0.02 * np.cos(3.0 * t)], -1)

    def at(self, times: np.ndarray, offset: float) -> np.ndarray:
        return qexp(self._r(np.asarray(times, float)))

    def samples(self, times: np.ndarray, offset: float) -> np.ndarray:
        t = np.asarray(times, float)
        gyro = (self._r(t + 1e-4) - self._r(t - 1e-4)) / 2e-4
        return np.concatenate([gyro, np.broadcast_to([0.0, 0.0, 9.81], gyro.shape)], -1).astype(np.float32)


def _frames(n: int) -> list[av.VideoFrame]:
    """A blurred noise texture (360 x 640) drifting a few pixels per frame."""
    rng = np.random.default_rng(3)
    tex = cv2.GaussianBlur(rng.uniform(0, 255, (460, 800)).astype(np.float32), (0, 0), 3.0)
    tex = cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    out = []
    for k in range(n):
        x, y = int(3 * k) % 150, int(40 + 30 * np.sin(k / 9.0))
        out.append(av.VideoFrame.from_ndarray(np.ascontiguousarray(tex[y : y + 360, x : x + 640]), format="gray"))
    return out


@pytest.fixture(scope="module")
def shipped():
    return load_network(shipped_checkpoint(ONLINE_NAME))


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """The angle between two rotations (normalised; ``2 atan2(|a - b|, |a + b|)``, accurate at small angles)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    b = b if np.dot(a, b) >= 0 else -b
    return float(np.degrees(2 * np.arctan2(np.linalg.norm(a - b), np.linalg.norm(a + b))))


@pytest.mark.parametrize("L", [3, 5])
def test_the_kept_rows_equal_the_head_inputs_and_the_corrections_the_re_run_windows(shipped, L):
    net, cfg = shipped
    torch.set_num_threads(1)
    path = ModelPath(net, cfg, WALKSNAIL_AVATAR_PRO, 0.01, lookahead=L)
    assert path._steps is not None and path._steps.fusion.attn  # the stepped head, the attention's rows
    track, frames = _Track(), _frames(N)
    rows_err = fused_err = corr_ref = corr_rerun = 0.0
    D = net.fusion.out_dim
    checked = set()
    for k in range(N):
        t0 = k / FPS
        path.see(frames[k], t0, track, 0.0)
        path.push(t0 + 0.005, track.at(np.array(t0 + 0.005), 0.0), track.at(t0 + np.linspace(0, 0.01, 9), 0.0))
        e = path._n - 1 - L
        if e < 0:
            continue
        starts = [s for s, _ in path._starts(e, None)]
        with torch.no_grad():
            rows = path._steps.rows(starts, e)  # this frame's rows again (kept and provisional)
            got = path._steps.at(e, rows)
            for s in starts:
                last = min(e + path.A, s + path.T - 1)
                r, p, bank, f_v, f_i = path._inputs(s, last)
                x, off = net.head_inputs(f_v, f_i, r, p, bank)
                assert len(rows[s]) == last + 1 - s
                for i, (xr, o, rr, pr) in enumerate(rows[s]):
                    fused_err = max(fused_err, float((xr[:D] - x[0, i, :D]).abs().max() / x[0, i, :D].abs().max()))
                    d = max((xr[D:] - x[0, i, D:]).abs().max(), (o - off[0, i]).abs().max())
                    d = max(d, (rr - r[0, i]).abs().max(), (pr - p[0, i]).abs().max())
                    rows_err = max(rows_err, float(d))
                corr_ref = max(corr_ref, _angle_deg(got[s], path._window_at(s, e)))
                corr_rerun = max(corr_rerun, _angle_deg(got[s], path._window(s, last)[e - s]))
                checked.add(s)
    assert len(checked) >= 4 and len(path._steps._win) <= 2  # several windows, only the live ones kept
    assert rows_err == 0.0 and fused_err < 1e-6, (rows_err, fused_err)  # the path features: the same arithmetic
    assert corr_ref < 1e-5 and corr_rerun < 1e-5, (corr_ref, corr_rerun)
    print(f"L={L}: fusion rows {fused_err:.1e} (relative), corrections {corr_ref:.1e} / {corr_rerun:.1e} deg")


def test_the_fusion_rows_equal_the_fusion_over_the_window(shipped):
    """Each row from the kept projections equals the fusion run over the window's steps (rows of any range)."""
    from fwstab.live.model_rows import FusionRows

    net, _ = shipped
    g = torch.Generator().manual_seed(2)
    f_v, f_i = list(torch.randn(40, 128, generator=g)), list(torch.randn(40, 128, generator=g))
    rows = FusionRows(net.fusion)
    with torch.no_grad():
        for a, b in zip(f_v, f_i, strict=True):
            rows.step(a, b)
        rows.drop(4)
        ref = net.fusion(torch.stack(f_v[10:40])[None], torch.stack(f_i[10:40])[None])[0]
        got = rows.rows(f_v[4:], f_i[4:], 6, 6, 35)
        one = rows.rows(f_v[4:], f_i[4:], 6, 20, 20)
    assert got.shape == ref.shape and (got - ref).abs().max() < 1e-5
    assert (one[0] - ref[14]).abs().max() < 1e-5 and (ref[14] - ref[13]).abs().max() > 1e-2

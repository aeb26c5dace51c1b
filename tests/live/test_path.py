"""The live paths: the crop budget against the exact crop test, the fixed look-ahead, the pull that keeps the
output inside the source, the plain path equal to the causal smoother."""

from __future__ import annotations

import numpy as np
import torch

from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO
from fwstab.geometry.rotations import qexp, qmul
from fwstab.live.path import AdaptivePath, CropBudget, PlainPath, _toward
from fwstab.smoothing.causal import Causal
from fwstab.warp.zoom import border_points, crop_inside, lens_valid

W, H = 640, 360
CAM = WALKSNAIL_AVATAR_PRO.scaled(W, H)
ROWS = np.linspace(0, H - 1, 9)


def _inside(zoom, qv, qr):
    z = torch.full((len(qv),), zoom, dtype=torch.float64)
    pts = border_points(W, H, 32)
    qv, qr = torch.as_tensor(np.asarray(qv)), torch.as_tensor(np.asarray(qr))
    return crop_inside(CAM, z, qv, qr, width=W, height=H, points=pts, valid=lens_valid(CAM)).numpy()


def _rows(q_mid, rate, readout=0.01):
    """Per-row real cameras of a frame turning at ``rate`` (rad/s, body) around its mid row."""
    return qmul(q_mid[None], qexp((ROWS / H - 0.5)[:, None] * readout * rate[None]))


def test_the_budget_keeps_corrections_inside_and_is_tight():
    budget = CropBudget(CAM, 1.15, W, H, ROWS)
    rng = np.random.default_rng(0)
    qv, qv_more, qr, shares = [], [], [], []
    for _ in range(150):
        q_mid = qexp(rng.normal(size=3) * 0.5)
        rows = _rows(q_mid, rng.normal(size=3) * 4.0)
        v = qmul(q_mid, qexp(rng.normal(size=3) * 0.1))  # ~6 deg per axis: often beyond the crop
        s = budget.share(q_mid, v, rows)
        shares.append(s)
        qv.append(_toward(q_mid, v, s))
        qv_more.append(_toward(q_mid, v, min(1.0, 1.15 * s + 0.02)))
        qr.append(rows)
    shares = np.asarray(shares)
    assert 0.2 < (shares < 1).mean() < 0.9
    assert _inside(1.15, qv, qr).mean() >= 0.98  # the linearised budget (safety 0.9) misses hardly any
    assert _inside(1.15, qv_more, qr)[shares < 1].mean() < 0.5  # and asks for little more than needed


def _pan(n=120, fps=60.0, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    ang = np.c_[0.02 * np.sin(2 * np.pi * 9 * t) + 0.01 * rng.normal(size=n), 1.5 * t, 0.01 * np.sin(7 * t)]
    return t, qexp(ang)


def test_an_output_frame_depends_on_the_next_lookahead_frames_only():
    t, q = _pan()
    L, k = 3, 60
    outs = []
    for future in (q, qmul(q, qexp(np.tile([0.0, 0.3, 0.0], (len(q), 1))))):
        qq = np.r_[q[: k + L + 1], future[k + L + 1 :]]
        path = AdaptivePath(0.25, L, budget=CropBudget(CAM, 1.15, W, H, ROWS))
        got = [v for i in range(len(t)) for v in path.push(t[i], qq[i], np.tile(qq[i], (len(ROWS), 1)))]
        outs.append(np.asarray(got + path.finish()))
    assert len(outs[0]) == len(t)
    assert np.array_equal(outs[0][: k + 1], outs[1][: k + 1]) and not np.allclose(outs[0][k + 5], outs[1][k + 5])


def test_the_pull_keeps_a_fast_pan_inside_where_the_plain_causal_path_leaves():
    t, q = _pan()  # 1.5 rad/s: the causal filter lags ~0.3 rad behind, far beyond a 15 % crop
    rows = [_rows(qi, np.array([0.0, 1.5, 0.0])) for qi in q]
    budget = CropBudget(CAM, 1.15, W, H, ROWS)
    plain = PlainPath(Causal(0.25, 3).stream(), budget)
    pulled = AdaptivePath(0.25, 3, speed_ref=0.0, budget=budget)  # the time constant kept: only the pull helps
    adaptive = AdaptivePath(0.25, 3, budget=budget)  # 1.5 rad/s: the time constant falls to 2/3
    got = {}
    for name, path in (("plain", plain), ("pulled", pulled), ("adaptive", adaptive)):
        got[name] = np.asarray([v for i in range(len(t)) for v in path.push(t[i], q[i], rows[i])] + path.finish())
    assert _inside(1.15, got["plain"], rows).mean() < 0.5 and plain.counts.outside > 50
    assert _inside(1.15, got["pulled"], rows).all() and pulled.counts.pulled > 50 and pulled.counts.outside == 0
    assert _inside(1.15, got["adaptive"], rows).all() and adaptive.counts.pulled < pulled.counts.pulled
    assert adaptive.counts.frames == pulled.counts.frames == plain.counts.frames == len(t)


def test_the_plain_path_is_the_causal_smoother_frame_by_frame():
    t, q = _pan()
    path = PlainPath(Causal(0.25, 3).stream())
    got = np.asarray([v for i in range(len(t)) for v in path.push(t[i], q[i], q[i][None])] + path.finish())
    assert np.array_equal(got, Causal(0.25, 3).smooth(t, q))

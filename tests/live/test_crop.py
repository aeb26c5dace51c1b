"""The crop keeper: the output stays inside where the path would leave the source, a path far from the boundary
passes unchanged, and the shake the per-frame clamp lets through is kept out."""

from __future__ import annotations

import numpy as np

from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO
from fwstab.geometry.rotations import qconj, qexp, qlog, qmul
from fwstab.live.crop import CropKeeper, KeptPath
from fwstab.live.path import CropBudget, PlainPath, _toward
from fwstab.smoothing.causal import Causal
from fwstab.warp.zoom import border_points, crop_inside, lens_valid

W, H = 640, 360
CAM = WALKSNAIL_AVATAR_PRO.scaled(W, H)
ROWS = np.linspace(0, H - 1, 9)
FPS = 60.0


def _inside(zoom, qv, qr):
    z = np.full((len(qv),), zoom, dtype=np.float64)
    qv, qr = np.asarray(qv, dtype=np.float64), np.asarray(qr, dtype=np.float64)
    return np.asarray(
        crop_inside(CAM, z, qv, qr, width=W, height=H, points=border_points(W, H, 32), valid=lens_valid(CAM))
    )


def _flight(n, pan, jitter, seed=0):
    """Real cameras: a yaw pan at ``pan`` rad/s from 1 s on (still before; 1.5 rad/s: the 0.25 s filter lags
    ~17 deg behind, a 1.15 crop allows ~13), 9 Hz shake of ``jitter`` rad and noise; per-row cameras of a 10 ms
    readout."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FPS
    yaw = pan * np.maximum(t - 1.0, 0.0)
    ang = np.c_[jitter * np.sin(2 * np.pi * 9 * t) + 0.2 * jitter * rng.normal(size=n), yaw,
                0.5 * jitter * np.sin(2 * np.pi * 7 * t + 1.0)]  # fmt: skip
    q = qexp(ang)
    w = np.gradient(ang, t, axis=0)
    rows = [qmul(qi[None], qexp((ROWS / H - 0.5)[:, None] * 0.01 * wi[None])) for qi, wi in zip(q, w, strict=True)]
    return t, q, rows


def _run(path, t, q, rows):
    return np.asarray([v for i in range(len(t)) for v in path.push(t[i], q[i], rows[i])] + path.finish())


def _shake(qv):
    """rad: the RMS of the output's angular acceleration per frame^2 (what is left of the shake)."""
    w = qlog(qmul(qv[1:], qconj(qv[:-1])))
    return float(np.sqrt(np.mean(np.sum(np.diff(w, axis=0) ** 2, axis=1))))


def test_the_keeper_keeps_a_path_inside_that_would_leave_the_source():
    t, q, rows = _flight(240, 1.5, 0.01)
    budget = CropBudget(CAM, 1.15, W, H, ROWS)
    plain = PlainPath(Causal(0.25, 3).stream(), budget)
    kept = KeptPath(PlainPath(Causal(0.25, 3).stream()), CropKeeper(budget, 3))
    got_plain, got = _run(plain, t, q, rows), _run(kept, t, q, rows)
    assert plain.counts.outside > 80 and _inside(1.15, got_plain, rows).mean() < 0.7
    assert len(got) == len(t) and _inside(1.15, got, rows).all()
    assert kept.counts.outside == 0 and kept.counts.pulled > 80 and kept.counts.frames == len(t)


def test_a_path_far_from_the_boundary_passes_unchanged():
    t, q, rows = _flight(180, 0.0, 0.004)
    budget = CropBudget(CAM, 1.15, W, H, ROWS)
    plain = _run(PlainPath(Causal(0.25, 3).stream()), t, q, rows)
    kept = KeptPath(PlainPath(Causal(0.25, 3).stream()), CropKeeper(budget, 3))
    assert np.array_equal(_run(kept, t, q, rows), plain) and kept.counts.pulled == 0


def test_the_keeper_lets_through_less_shake_than_the_clamp():
    t, q, rows = _flight(240, 1.2, 0.01)  # the path's lag brushes the crop's boundary through the pan
    budget = CropBudget(CAM, 1.15, W, H, ROWS)
    plain = _run(PlainPath(Causal(0.25, 3).stream()), t, q, rows)
    clamp = np.asarray([_toward(q[i], plain[i], budget.share(q[i], plain[i], rows[i])) for i in range(len(t))])
    kept = _run(KeptPath(PlainPath(Causal(0.25, 3).stream()), CropKeeper(budget, 3)), t, q, rows)
    assert _inside(1.15, clamp, rows).all() and _inside(1.15, kept, rows).all()
    real, s_plain, s_clamp, s_kept = _shake(q), _shake(plain), _shake(clamp), _shake(kept)
    # real 7.0e-3, plain 1.14e-3, the clamp 1.43e-3 (the shake it lets through), kept 6.0e-4
    assert s_plain < 0.2 * real and s_clamp > 1.2 * s_plain and s_kept < 0.6 * s_clamp


def test_a_kept_frame_depends_on_the_next_lookahead_frames_only():
    t, q, rows = _flight(150, 1.5, 0.01)
    L, k = 3, 100  # deep in the pan: the keeper pulls there
    outs = []
    for turn in (0.0, 0.3):
        qq = np.r_[q[: k + L + 1], qmul(q[k + L + 1 :], qexp(np.tile([0.0, turn, 0.0], (len(q) - k - L - 1, 1))))]
        rr = rows[: k + L + 1] + [qmul(ri, qexp(np.tile([0.0, turn, 0.0], (len(ROWS), 1)))) for ri in rows[k + L + 1 :]]
        kept = KeptPath(PlainPath(Causal(0.25, L).stream()), CropKeeper(CropBudget(CAM, 1.15, W, H, ROWS), L))
        outs.append(_run(kept, t, qq, rr))
        assert kept.counts.pulled > 40
    assert np.array_equal(outs[0][: k + 1], outs[1][: k + 1]) and not np.allclose(outs[0][k + 5], outs[1][k + 5])


def test_live_path_adaptive_is_the_method_stream_through_the_keeper_unless_clamp():
    from fwstab.live.path import AdaptivePath
    from fwstab.live.run import LiveOptions, live_path

    budget = CropBudget(CAM, 1.15, W, H, ROWS)
    kept = live_path(Causal(0.25, 3).stream(), LiveOptions(), budget)
    clamp = live_path(Causal(0.25, 3).stream(), LiveOptions(crop="clamp"), budget)
    assert isinstance(kept, KeptPath) and isinstance(kept.inner, PlainPath) and kept.lookahead == 3
    assert isinstance(clamp, AdaptivePath) and clamp.budget is budget

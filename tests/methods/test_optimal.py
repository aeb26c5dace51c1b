"""fwstab.methods.optimal on a tiny synthetic clip: the crop budget holds under the shared zoom's own test,
frames it cannot hold are named, bad options are one line."""

from __future__ import annotations

import numpy as np
import pytest

from fwstab.data.source import load_source
from fwstab.errors import InputError
from fwstab.geometry.rotations import qangle_between
from fwstab.methods import PlanContext
from fwstab.methods.optimal import Optimal
from fwstab.synth.generate import ClipSpec, VideoConfig
from fwstab.warp.zoom import required_zoom


@pytest.fixture
def ctx(synthetic_clip):
    d = synthetic_clip(ClipSpec("roll", 21, VideoConfig(width=160, height=90, fps=30.0, duration_s=1.0)))
    src = load_source(d, time_offset=0.0)
    return PlanContext(src, (0, src.n_frames), np.linspace(0.0, 89.0, 9))


def test_the_path_keeps_every_border_point_inside_at_max_zoom(ctx):
    m = Optimal(max_zoom=1.1)
    plan = m.plan(ctx)
    z, bad = required_zoom(ctx.source.camera, plan.q_virtual, plan.q_rows, max_zoom=3.0, samples_per_side=32)
    assert z.max() <= 1.1 + 2e-3 and not bad.any()
    assert plan.unheld.size == 0
    # it did smooth: the virtual camera turns less from frame to frame than the real one
    real = ctx.real_path()
    step_v = qangle_between(plan.q_virtual[1:], plan.q_virtual[:-1])
    step_r = qangle_between(real.q_mid[1:], real.q_mid[:-1])
    assert np.sqrt((np.diff(step_v) ** 2).mean()) < 0.5 * np.sqrt((np.diff(step_r) ** 2).mean())


def test_a_budget_that_cannot_hold_names_the_frames(ctx, caplog):
    m = Optimal(max_zoom=1.0, margin_px=20.0)  # 20 px inside at no zoom: impossible everywhere
    plan = m.plan(ctx)
    assert plan.unheld.tolist() == list(range(ctx.source.n_frames))
    warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert any(f"cannot keep frame(s) 0-{ctx.source.n_frames - 1} inside the source" in w for w in warned)
    assert np.all(np.isfinite(plan.q_virtual))


@pytest.mark.parametrize(
    ("kw", "msg"),
    [
        ({"max_zoom": 0.9}, "method.max_zoom must be >= 1"),
        ({"norm": "l3"}, "method.norm must be l1 or l2"),
        ({"jerk": -1.0}, "method.jerk must be >= 0"),
        ({"follow_path": "model"}, "method.follow_path must be"),
    ],
)
def test_bad_options_are_one_line(kw, msg):
    with pytest.raises(InputError, match=msg):
        Optimal(**kw)


def test_an_unknown_option_is_one_line():
    from omegaconf import OmegaConf

    from fwstab.methods import build_method

    with pytest.raises(InputError, match=r"method.foo: not an option of Optimal"):
        build_method(OmegaConf.create({"_target_": "fwstab.methods.optimal.Optimal", "foo": 1}))
    m = build_method(OmegaConf.create({"_target_": "fwstab.methods.optimal.Optimal", "max_zoom": 1.2}))
    assert isinstance(m, Optimal) and m.max_zoom == 1.2


def test_the_horizon_lock_inside_the_budget(synthetic_clip):
    """optimal levels its own path: with horizon_lock=1 its roll against the estimated gravity falls (5.7 deg
    -> 0.1 deg RMS on this banked turn) while the crop budget still holds; the post-step breaks it (1.17)."""
    from dataclasses import replace

    from fwstab.geometry.rotations import qconj, qmul
    from fwstab.imu.gravity import roll_pitch_to_gravity
    from fwstab.methods.horizon import gravity_world, lock_horizon, mid_row_real, plan_levelled

    d = synthetic_clip(ClipSpec("open_space", 5, VideoConfig(width=160, height=90, fps=30.0, duration_s=1.0)))
    src = load_source(d, time_offset=0.0)
    ctx = PlanContext(src, (0, src.n_frames), np.linspace(0.0, 89.0, 9))
    m = Optimal(max_zoom=1.1)
    plain = m.plan(ctx)
    locked = plan_levelled(m, ctx, 1.0)
    g = gravity_world(ctx, plain.t, mid_row_real(plain.q_rows, ctx.rows, 90))

    def roll(q):
        p = np.concatenate([np.zeros((len(g), 1)), g], 1)
        return np.degrees(np.abs(roll_pitch_to_gravity(qmul(qmul(qconj(q), p), q)[:, 1:])[0]))

    cam = ctx.source.camera
    assert np.sqrt((roll(locked.q_virtual) ** 2).mean()) < 0.5 * np.sqrt((roll(plain.q_virtual) ** 2).mean())
    z, _ = required_zoom(cam, locked.q_virtual, locked.q_rows, max_zoom=3.0, samples_per_side=32)
    post = lock_horizon(plain, replace(ctx), 1.0)
    z_post, _ = required_zoom(cam, post.q_virtual, post.q_rows, max_zoom=3.0, samples_per_side=32)
    assert z.max() <= 1.1 + 2e-3 < z_post.max()


def test_the_default_margin_scales_with_the_source_width(ctx, monkeypatch):
    """margin_px null: 0.5 px per 640 px of width (the border bulges between samples more at higher resolution)."""
    import fwstab.methods.optimal as opt

    seen = []
    real = opt.crop_constraints

    def spy(camera, q_rows, max_zoom, samples, margin, **kw):
        seen.append(margin)
        return real(camera, q_rows, max_zoom, samples, margin, **kw)

    monkeypatch.setattr(opt, "crop_constraints", spy)
    Optimal().plan(ctx)
    Optimal(margin_px=2.0).plan(ctx)
    assert seen == [0.5 * ctx.source.camera.width / 640, 2.0]


def test_the_default_is_the_lowpass_path_where_the_budget_holds_it(ctx):
    """relative + velocity only, follow_path lowpass (the defaults): with a budget wide enough for the
    low-pass path, the output's deviation from it does not change from frame to frame (the low-pass path up to one
    constant rotation, which the cost does not see), while the real camera's deviation does; the Grundmann-style
    costs on the camera (relative false) give another path. On this 1 s clip the low-pass path needs zoom 1.028,
    yet one constant rotation of it fits 1.005: the constraints choose the constant."""
    from fwstab.geometry.rotations import qconj, qlog, qmul
    from fwstab.smoothing.lowpass import LowPass

    real = ctx.real_path()
    target = LowPass().smooth(real.t, real.q_mid)
    z_target, _ = required_zoom(ctx.source.camera, target, real.q_rows, max_zoom=3.0, samples_per_side=32)
    wide = float(z_target.max()) + 0.2

    def jitter_deg(q):  # RMS frame-to-frame change of the deviation from the low-pass path
        d = qlog(qmul(qconj(target), q))
        return float(np.degrees(np.sqrt((np.diff(d, axis=0) ** 2).sum(-1).mean())))

    loose = Optimal(max_zoom=wide).plan(ctx)
    tight = Optimal(max_zoom=1.005).plan(ctx)
    camera = Optimal(max_zoom=wide, relative=False, velocity=0.0, acceleration=10.0, jerk=1e5).plan(ctx)
    paths = (real.q_mid, loose.q_virtual, tight.q_virtual, camera.q_virtual)
    j_real, j_loose, j_tight, j_cam = (jitter_deg(q) for q in paths)
    assert j_loose < 0.01 * j_real
    assert z_target.max() > 1.02 and j_tight < 0.01 * j_real and j_cam > 0.1 * j_real
    z, _ = required_zoom(ctx.source.camera, tight.q_virtual, tight.q_rows, max_zoom=3.0, samples_per_side=32)
    assert z.max() <= 1.005 + 2e-3

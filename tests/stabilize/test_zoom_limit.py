"""The zoom limit's feedback (fwstab.stabilize.zoom_limit): a smoother that can smooths less where its path
needs more than max_zoom, until the crop fits (or the re-plans run out)."""

from __future__ import annotations

import numpy as np
import pytest
from hydra import compose, initialize_config_module

from fwstab.apps.stabilize import stabilize
from fwstab.data.source import load_source
from fwstab.errors import InputError
from fwstab.geometry.rotations import qangle_between, qexp
from fwstab.methods import PlanContext
from fwstab.methods.smoother import SmootherMethod
from fwstab.smoothing import GyroflowDefault, Plain3D
from fwstab.smoothing.causal import Causal
from fwstab.stabilize.zoom_limit import THRESHOLDS, fit_zoom_limit, lower_limit, spread_limit
from fwstab.synth.generate import ClipSpec, VideoConfig
from fwstab.warp.zoom import AdaptiveZoom, required_zoom


def _shaky(n: int = 240, fps: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    """A slow pan with an 8 Hz pitch shake of 2 deg and a 2 s burst of 6 deg in the middle."""
    t = np.arange(n) / fps
    amp = np.radians(np.where((t > 1.0) & (t < 3.0), 6.0, 2.0))
    r = np.stack([amp * np.sin(2 * np.pi * 8 * t), 0.2 * t, np.zeros(n)], axis=1)
    return t, qexp(r)


def test_lower_limit_takes_the_smaller_of_the_ratio_and_the_threshold():
    c = lower_limit(np.ones(4), np.array([1, 3]), np.array([1.2, 2.2]), 1.1, 0)
    assert c == pytest.approx([1.0, 1.1 / 1.2, 1.0, 0.5])  # min(ratio, 0.95): 0.917 and 0.5
    c2 = lower_limit(c, np.array([0]), np.array([1.1001]), 1.1, 7)  # ratio ~1: the last threshold, 0.8
    assert c2[0] == pytest.approx(THRESHOLDS[-1]) and c2[1:] == pytest.approx(c[1:])


def test_the_spread_limit_is_a_widened_smooth_dip():
    t = np.arange(120) / 60.0
    c = np.ones(120)
    c[60] = 0.5
    s = spread_limit(t, c)
    assert s.min() < 0.7 and s[54:67].max() < 0.8  # +-6 frames (0.1 s) held low, not one
    assert s[:30] == pytest.approx(1.0, abs=0.01) and np.all(np.abs(np.diff(s)) < 0.12)
    assert np.array_equal(spread_limit(t, np.ones(120)), np.ones(120))


@pytest.mark.parametrize("smoother", [GyroflowDefault(), Plain3D(0.5)])
def test_a_limit_of_one_is_the_plain_smoothing_and_a_lower_one_follows_the_real_camera(smoother):
    t, q = _shaky()
    assert np.array_equal(smoother.smooth_limited(t, q, np.ones(len(t))), smoother.smooth(t, q))
    limit = np.ones(len(t))
    limit[100:140] = 0.02
    free, held = smoother.smooth(t, q), smoother.smooth_limited(t, q, limit)
    dev_free, dev_held = qangle_between(free, q), qangle_between(held, q)
    assert dev_held[100:140].max() < 0.6 * dev_free[100:140].max()
    change = qangle_between(held, free)
    assert change[:20].max() < 0.2 * change[100:140].max()  # far from the lowered frames, little changed
    with pytest.raises(ValueError, match="values in"):
        smoother.smooth_limited(t, q, np.zeros(len(t)))


@pytest.fixture
def ctx(synthetic_clip):
    d = synthetic_clip(ClipSpec("roll", 21, VideoConfig(width=160, height=90, fps=30.0, duration_s=1.5)))
    src = load_source(d, time_offset=0.0)
    return PlanContext(src, (0, src.n_frames), np.linspace(0.0, 89.0, 9))


def _fit(method, ctx, policy):
    from dataclasses import replace

    plan = method.plan(ctx)
    replan = (lambda c: method.plan(replace(ctx, smoothing_limit=c))) if method.limits_smoothing else None
    cam = ctx.source.camera
    return plan, fit_zoom_limit(plan, replan, policy, cam, (cam.width, cam.height), float(ctx.source.fps))


@pytest.mark.parametrize("method", [SmootherMethod(GyroflowDefault()), SmootherMethod(Plain3D(time_constant=1.0))])
def test_the_re_plans_bring_the_crop_inside_the_limit(ctx, method):
    cam = ctx.source.camera
    unlimited, _ = _fit(method, ctx, AdaptiveZoom())
    need, _ = required_zoom(cam, unlimited.q_virtual, unlimited.q_rows)
    limit = 1.0 + 0.5 * (float(need.max()) - 1.0)  # half the zoom the free path needs
    off = AdaptiveZoom(max_zoom=limit, limit_iterations=0)
    _, clamped = _fit(method, ctx, off)
    over_clamped = int(clamped.infeasible.sum())
    assert over_clamped > 0 and clamped.replans == 0  # limit_iterations=0: the path is kept, borders show
    assert np.array_equal(clamped.plan.q_virtual, unlimited.q_virtual)
    on = AdaptiveZoom(max_zoom=limit, limit_iterations=30)
    _, fit = _fit(method, ctx, on)
    assert fit.replans >= 1 and fit.lowered >= over_clamped
    assert fit.infeasible.sum() < 0.25 * over_clamped
    need2, _ = required_zoom(cam, fit.plan.q_virtual, fit.plan.q_rows)
    assert np.count_nonzero(need2 > limit + 1e-3) == fit.infeasible.sum()
    assert fit.zoom.max() <= limit + 1e-9
    # it still smooths: the virtual camera turns less from frame to frame than the real one
    real = ctx.real_path()
    jerk = lambda q: np.sqrt((np.diff(qangle_between(q[1:], q[:-1])) ** 2).mean())  # noqa: E731
    assert jerk(fit.plan.q_virtual) < 0.7 * jerk(real.q_mid)
    assert fit.note(method.name, limit).startswith(f"zoom limit: {method.name} smoothed less on")


def test_nothing_over_the_limit_means_no_re_plan(ctx):
    plan, fit = _fit(SmootherMethod(GyroflowDefault()), ctx, AdaptiveZoom(max_zoom=3.0))
    assert fit.replans == 0 and fit.plan is plan and fit.note("x", 3.0) is None


def test_limit_iterations_out_of_range_is_one_line():
    with pytest.raises(InputError, match=r"limit_iterations must be in 0\.\.30"):
        AdaptiveZoom(limit_iterations=31)


def _cfg(overrides: list[str]):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        return compose("stabilize", overrides=overrides)


def test_a_zoom_limit_re_plans_the_smoother_until_the_crop_fits(synthetic_clip, tmp_path):
    """warp.zoom.max_zoom below what gyroflow_default's path needs: the smoother is re-run with less smoothing
    where it is exceeded (fwstab.stabilize.zoom_limit) until no frame shows borders; limit_iterations=0 keeps
    the path and names the frames instead."""
    clip = synthetic_clip(ClipSpec("roll", 21, VideoConfig(width=160, height=90, fps=30.0, duration_s=1.5)))
    base = [f"input={clip}", "time_offset=0.0", "sync=meta", "path_plot=false", "method=gyroflow_default"]
    free = stabilize(_cfg([*base, f"out={tmp_path / 'a.mp4'}"]))
    z0 = float(free.zoom.max())
    assert z0 > 1.02, "the test clip must need some zoom"
    limit = round(1.0 + 0.6 * (z0 - 1.0), 4)
    held = stabilize(_cfg([*base, f"out={tmp_path / 'b.mp4'}", f"warp.zoom.max_zoom={limit}"]))
    assert held.zoom.max() <= limit + 1e-9
    assert any(n.startswith("zoom limit: GyroflowDefault smoothed less on") for n in held.notes)
    assert not any("need more zoom" in n for n in held.notes)
    kept = stabilize(
        _cfg([*base, f"out={tmp_path / 'c.mp4'}", f"warp.zoom.max_zoom={limit}", "warp.zoom.limit_iterations=0"])
    )
    assert np.array_equal(kept.plan.q_virtual, free.plan.q_virtual)
    assert any("need more zoom than max_zoom" in n for n in kept.notes)


def test_any_imu_method_follows_the_real_camera_closer_where_the_limit_is_exceeded(synthetic_clip, tmp_path):
    """method=causal cannot smooth less itself: its correction is scaled toward the real camera
    (zoom_limit.toward_real) until the crop fits; a limit of 1 leaves the path as it is."""
    from fwstab.stabilize.zoom_limit import toward_real

    clip = synthetic_clip(ClipSpec("roll", 21, VideoConfig(width=160, height=90, fps=30.0, duration_s=1.5)))
    src = load_source(clip, time_offset=0.0)
    ctx = PlanContext(src, (0, src.n_frames), np.linspace(0.0, 89.0, 9))
    plan = SmootherMethod(Causal(lookahead=3)).plan(ctx)
    same = toward_real(plan, ctx.rows, 90, np.ones(len(plan.t)))
    assert np.allclose(same.q_virtual, plan.q_virtual, atol=1e-12)
    base = [f"input={clip}", "time_offset=0.0", "sync=meta", "path_plot=false", "method=causal"]
    free = stabilize(_cfg([*base, f"out={tmp_path / 'a.mp4'}"]))
    limit = round(1.0 + 0.6 * (float(free.zoom.max()) - 1.0), 4)
    assert limit > 1.01
    held = stabilize(_cfg([*base, f"out={tmp_path / 'b.mp4'}", f"warp.zoom.max_zoom={limit}"]))
    assert any(n.startswith("zoom limit: Causal smoothed less on") for n in held.notes)
    assert not any("need more zoom" in n for n in held.notes) and held.zoom.max() <= limit + 1e-9


def test_the_zoom_guard_keeps_the_fallbacks_zoom(ctx):
    """A plan = a smooth fallback (gyroflow_default's path) with its correction enlarged over frames 15..30:
    guarded, its crop (mean 1 / zoom) is back to the fallback's and the enlargement is cut there; a plan that
    costs no crop, or one without a fallback, is kept."""
    from dataclasses import replace

    from fwstab.geometry.rotations import qconj, qlog, qmul
    from fwstab.stabilize.zoom_limit import guard_zoom

    cam = ctx.source.camera
    size, fps = (cam.width, cam.height), float(ctx.source.fps)
    fb_plan = SmootherMethod(GyroflowDefault()).plan(ctx)
    n = len(fb_plan.q_virtual)
    real = ctx.real_path().q_mid
    gain = np.ones(n)
    gain[15:30] += 1.5 * np.sin(np.linspace(0, np.pi, 15))  # the correction from the real camera up to 2.5x
    q_v = qmul(real, qexp(gain[:, None] * qlog(qmul(qconj(real), fb_plan.q_virtual))))
    plan = replace(fb_plan.with_virtual(q_v), q_fallback=fb_plan.q_virtual)
    zoom = lambda p: AdaptiveZoom()(cam, p.q_virtual, p.q_rows, *size, fps).zoom  # noqa: E731
    z_fb, z_plan = zoom(fb_plan), zoom(plan)
    crop = lambda z: float(np.mean(1.0 / z))  # noqa: E731
    assert (z_plan - z_fb).max() > 0.01 and crop(z_plan) < crop(z_fb) - 0.003  # the swing costs zoom
    guarded, lowered = guard_zoom(plan, AdaptiveZoom(), cam, size, fps)
    assert guarded.q_fallback is None and 0 < lowered <= n
    assert crop(zoom(guarded)) >= crop(z_fb) - 1e-3 - 1e-9
    # a plan that costs no crop (here the fallback itself) is kept
    kept, k0 = guard_zoom(replace(fb_plan, q_fallback=fb_plan.q_virtual), AdaptiveZoom(), cam, size, fps)
    assert k0 == 0 and np.array_equal(kept.q_virtual, fb_plan.q_virtual)
    moved = qangle_between(guarded.q_virtual, plan.q_virtual)
    assert moved[15:30].max() > 0.3 * qangle_between(plan.q_virtual, fb_plan.q_virtual).max()  # cut there
    same, k = guard_zoom(replace(plan, q_fallback=None), AdaptiveZoom(), cam, size, fps)
    assert k == 0 and same.q_virtual is plan.q_virtual


def test_a_frame_the_real_camera_cannot_hold_is_not_pulled_toward_it(ctx):
    """Frame 20 rolled +-20 deg across its rows (a rolling-shutter wobble the real camera itself needs zoom 1.24
    for): gyroflow_default's path needs 1.14 there, over max_zoom 1.1 but below that floor; moving it toward the
    real camera (Gyroflow's loop) would only raise its need, so no re-plan is made and the path is kept, the one
    frame named over the limit."""
    from dataclasses import replace

    from fwstab.geometry.rotations import qmul
    from fwstab.stabilize.zoom_limit import toward_real

    cam = ctx.source.camera
    size, fps = (cam.width, cam.height), float(ctx.source.fps)
    plan = SmootherMethod(GyroflowDefault()).plan(ctx)
    q_rows = np.array(plan.q_rows)
    skew = np.zeros((*q_rows.shape[:2], 3))
    skew[20, :, 2] = np.radians(40.0) * (ctx.rows - 44.5) / 89.0
    plan = replace(plan, q_rows=qmul(q_rows, qexp(skew)))
    need = lambda p: required_zoom(cam, p.q_virtual[20:21], p.q_rows[20:21], max_zoom=3.0)[0][0]  # noqa: E731
    floor = need(plan.with_virtual(np.asarray(plan.plot_real)))
    assert 1.1 < need(plan) < floor - 0.05
    pulled = toward_real(plan, ctx.rows, cam.height, np.full(len(plan.t), 0.5))
    assert need(pulled) > need(plan) + 0.02  # halfway to the real camera costs more zoom, not less
    policy = AdaptiveZoom(max_zoom=1.1, limit_iterations=30)
    fit = fit_zoom_limit(plan, lambda c: toward_real(plan, ctx.rows, cam.height, c), policy, cam, size, fps)
    assert fit.replans == 0 and fit.plan is plan
    assert np.flatnonzero(fit.infeasible).tolist() == [20]

"""Zoom / crop policies: the adaptive zoom keeps the whole output crop inside the source and the lens."""

from __future__ import annotations

import importlib.resources
import math
import time

import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO, PinholeCamera
from fwstab.geometry.rolling_shutter import mid_row_time, row_times
from fwstab.geometry.rotations import qexp, qmul
from fwstab.smoothing import Plain3D
from fwstab.synth.flight import FlightConfig, FlightModel
from fwstab.warp.core import output_K, output_to_source
from fwstab.warp.zoom import (
    DEFAULT_FIXED_ZOOM,
    AdaptiveZoom,
    FixedZoom,
    adaptive_zoom,
    border_points,
    crop_fraction,
    crop_report,
    fixed_zoom,
    lens_valid,
    required_zoom,
    smooth_zoom,
)

CONF = importlib.resources.files("fwstab.conf")
PIN = PinholeCamera(160, 90, 100.0, 100.0, 79.5, 44.5)
FISH = WALKSNAIL_AVATAR_PRO.scaled(160, 90)
ID = np.array([1.0, 0.0, 0.0, 0.0])


def _still(n: int, rows: int = 1) -> np.ndarray:
    return np.tile(ID, (n, rows, 1))


def _map(camera, zoom, qv, qr, w, h, per_side):
    """Source pixels and camera-frame validity of dense border samples of every frame."""
    pts = border_points(w, h, per_side)
    n = len(qv)
    K = output_K(camera, np.asarray(zoom, dtype=np.float64), w, h)
    return output_to_source(np.broadcast_to(pts, (n, *pts.shape)), K, qv, qr, camera)


def _outside_px(camera, p: np.ndarray) -> np.ndarray:
    """How far (px) each sample lies outside ``[0, W-1] x [0, H-1]`` (0 inside)."""
    dx = np.maximum(0.0, np.maximum(-p[..., 0], p[..., 0] - (camera.width - 1)))
    dy = np.maximum(0.0, np.maximum(-p[..., 1], p[..., 1] - (camera.height - 1)))
    return np.maximum(dx, dy)


def test_border_points_cover_the_frame_border():
    p = border_points(160, 90, 8)
    assert len(p) == 4 * 8 - 4
    assert {(0.0, 0.0), (159.0, 0.0), (0.0, 89.0), (159.0, 89.0)} <= {tuple(x) for x in p}
    on_border = (p[:, 0] == 0) | (p[:, 0] == 159) | (p[:, 1] == 0) | (p[:, 1] == 89)
    assert on_border.all()


def test_virtual_equal_real_needs_no_zoom_on_a_centred_pinhole():
    n = 4
    z, bad = required_zoom(PIN, np.tile(ID, (n, 1)), _still(n), min_zoom=0.5, tol=1e-5)
    # the output at zoom 1 is the source itself: the minimum needed is 1 (to the bisection tolerance)
    np.testing.assert_allclose(z, 1.0, atol=2e-5)
    assert not bad.any()
    z1, _ = required_zoom(PIN, np.tile(ID, (n, 1)), _still(n))
    np.testing.assert_array_equal(z1, 1.0)  # min_zoom = 1 is feasible: returned exactly
    # a fisheye source holds more than its own focal length's pinhole view: below 1 when allowed
    zf, _ = required_zoom(FISH, np.tile(ID, (n, 1)), _still(n), min_zoom=0.3)
    assert 0.8 < zf[0] < 1.0


@pytest.mark.parametrize("deg", [2.0, 5.0, 10.0])
def test_constant_rotation_offset_needs_the_analytic_zoom(deg):
    """Pinhole, virtual = real ⊗ yaw(θ): the right edge's top corner decides. Solving
    ``(u cosθ + sinθ) / (cosθ - u sinθ) = cx / fx`` with ``u = cx / (fx z)`` gives ``z`` in closed form."""
    n = 3
    qv = np.tile(qexp(np.array([0.0, math.radians(deg), 0.0])), (n, 1))
    z, bad = required_zoom(PIN, qv, _still(n), tol=1e-6)
    th, c = math.radians(deg), PIN.cx / PIN.fx
    u = (c * math.cos(th) - math.sin(th)) / (math.cos(th) + c * math.sin(th))
    # the top corner's y must also fit: y' = v / (cosθ - u' sinθ) with v = cy / (fy z); x decides here
    z_x = c / u
    assert not bad.any()
    assert z[0] == pytest.approx(z_x, rel=1e-5)
    assert z[0] > 1.0 + 0.03 * deg
    # every dense border sample is inside at that zoom (edges map to straight lines: corners decide)
    p = _map(PIN, z, qv, _still(n), 160, 90, 64)
    assert _outside_px(PIN, p).max() < 1e-6
    # and it is the minimum: 0.1 % less zoom and a sample leaves the frame
    assert _outside_px(PIN, _map(PIN, z * 0.999, qv, _still(n), 160, 90, 64)).max() > 0.01


@pytest.fixture(scope="module")
def fisheye_flight():
    """A flapping flight through the Walksnail fisheye at 160x90, rolling shutter (9 rows per frame),
    virtual path = Plain 3D smoothing of the real mid-row path; 4 s at 60 fps."""
    fps, n, H, ro = 60.0, 240, 90, 0.01001
    fm = FlightModel("architecture", FlightConfig(), np.random.default_rng(1), 5.0)
    t_start = np.arange(n) / fps
    rows = np.linspace(0, H - 1, 9)
    q_rows = fm.true(row_times(t_start, H, ro, rows))
    t = mid_row_time(t_start, H, ro)
    qv = Plain3D().smooth(t, fm.true(t))
    return fps, qv, q_rows


def test_adaptive_zoom_keeps_every_border_sample_inside_the_fisheye_source(fisheye_flight):
    fps, qv, q_rows = fisheye_flight
    t0 = time.perf_counter()
    z, req = adaptive_zoom(FISH, qv, q_rows, fps=fps, smoothing_s=1.0, return_required=True)
    dt = time.perf_counter() - t0
    print(
        f"adaptive zoom, {len(z)} frames: {dt:.2f} s; required {req.min():.3f}-{req.max():.3f}, "
        f"smoothed {z.min():.3f}-{z.max():.3f}; {crop_report(z)}"
    )
    assert req.max() > 1.05  # the flapping needs a real crop
    assert np.all(z >= req)  # never below the per-frame requirement
    # dense samples (256 per side) at the required zoom: inside up to the bow of an edge between two of
    # the 32 samples per side through the fisheye (measured 0.01 px); at the smoothed zoom, strictly inside
    p = _map(FISH, req, qv, q_rows, 160, 90, 256)
    assert _outside_px(FISH, p).max() < 0.03
    assert _outside_px(FISH, _map(FISH, z, qv, q_rows, 160, 90, 64))[req < z - 1e-3].max() == 0.0
    # minimal: 0.2 % less zoom leaves the frame wherever the requirement is above min_zoom
    above = req > 1.0 + 1e-3
    assert above.any()
    out_less = _outside_px(FISH, _map(FISH, req[above] * 0.998, qv[above], q_rows[above], 160, 90, 32))
    assert np.all(out_less.max(axis=1) > 0.0)
    # and the smoothed curve is smooth: frame-to-frame steps far below those of the raw requirement
    assert np.abs(np.diff(z)).max() < 0.25 * np.abs(np.diff(req)).max()


def test_smooth_zoom_never_goes_below_the_requirement():
    rng = np.random.default_rng(0)
    for trial in range(20):
        n = int(rng.integers(2, 400))
        req = 1.0 + np.abs(rng.normal(0, 0.1, n)) * (rng.uniform(size=n) < 0.2)
        for s in (0.0, 0.1, 1.0, 3.0):
            z = smooth_zoom(req, 60.0, s)
            assert z.shape == req.shape and np.all(z >= req), (trial, s)
            if s == 0.0:
                np.testing.assert_array_equal(z, req)
    # the bound holds without the final max() safety net: check the raw weighted mean too
    from scipy.ndimage import convolve1d, maximum_filter1d

    req = 1.0 + (np.arange(300) == 150) * 0.3
    W = 30
    m = maximum_filter1d(req, 2 * W + 1, mode="nearest")
    h = np.hanning(2 * W + 3)[1:-1]
    raw = convolve1d(m, h / h.sum(), mode="nearest")
    assert np.all(raw >= req - 1e-12)
    z = smooth_zoom(req, 60.0, 0.5)
    assert z[150] == pytest.approx(1.3) and abs(z[150 - 2 * W - 1] - 1.0) < 1e-12  # rises within 2W frames, not before
    np.testing.assert_array_equal(smooth_zoom(np.full(50, 1.2), 60.0, 1.0), 1.2)


def test_lens_validity_rejects_rays_the_lens_cannot_see():
    ok_pin = lens_valid(PIN)
    rays = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 1e-3]])
    assert ok_pin(rays).tolist() == [True, False, True]
    barrel = PinholeCamera(160, 90, 100.0, 100.0, 79.5, 44.5, dist=(-0.3, 0.0, 0.0, 0.0, 0.0))
    # r (1 - 0.3 r²) stops increasing at r = 1/sqrt(0.9) ≈ 1.054
    edge = np.array([[1.0, 0.0, 1.0], [1.1, 0.0, 1.0]])
    assert lens_valid(barrel)(edge).tolist() == [True, False]
    ok_fish = lens_valid(FISH)
    assert FISH.theta_max == pytest.approx(math.pi)  # this profile's polynomial increases up to pi
    fish_rays = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    assert ok_fish(fish_rays).tolist() == [True, True, False]


def test_infeasible_frames_are_clamped_and_reported():
    n = 3
    qv = np.tile(qexp(np.array([0.0, math.radians(100.0), 0.0])), (n, 1))  # looking sideways
    z, bad = required_zoom(PIN, qv, _still(n), max_zoom=3.0)
    assert bad.all() and np.all(z == 3.0)
    az = AdaptiveZoom(max_zoom=3.0, smoothing_s=0.0)
    got = az(PIN, qv, _still(n))
    np.testing.assert_array_equal(got.zoom, 3.0)
    assert got.infeasible.sum() == n
    with pytest.warns(UserWarning, match="max_zoom"):
        adaptive_zoom(PIN, qv, _still(n), smoothing_s=0.0)
    with pytest.raises(ValueError, match="fps"):
        adaptive_zoom(PIN, qv, _still(n), smoothing_s=1.0)
    with pytest.raises(ValueError):
        required_zoom(PIN, qv, _still(n), min_zoom=2.0, max_zoom=1.0)


def test_output_size_and_margin():
    n = 2
    qv = np.tile(qexp(np.array([math.radians(3.0), 0.0, 0.0])), (n, 1))
    z_full, _ = required_zoom(PIN, qv, _still(n))
    z_half, _ = required_zoom(PIN, qv, _still(n), width=80, height=45)
    # the same field of view at half the pixels: the same zoom (to the half-pixel centre convention)
    assert z_half[0] == pytest.approx(z_full[0], rel=2e-2)
    z_m, _ = required_zoom(PIN, qv, _still(n), margin_px=2.0)
    assert z_m[0] > z_full[0]


def test_fixed_zoom_and_crop_fraction():
    np.testing.assert_array_equal(fixed_zoom(5, 1.25), 1.25)
    with pytest.raises(ValueError):
        fixed_zoom(3, 0.0)
    np.testing.assert_allclose(crop_fraction(np.array([0.8, 1.0, 1.25, 2.0])), [1.0, 1.0, 0.8, 0.5])
    rep = crop_report(np.array([1.0, 1.25, 2.0]))
    assert rep["crop_mean"] == pytest.approx((1 + 0.8 + 0.5) / 3)
    assert rep["crop_min"] == 0.5 and rep["zoom_max"] == 2.0
    assert rep["crop_area_mean"] == pytest.approx((1 + 0.64 + 0.25) / 3)
    assert DEFAULT_FIXED_ZOOM == pytest.approx(1 / 0.85)


def test_the_decisive_window_gives_the_same_smoothed_zoom_with_fewer_evaluations(fisheye_flight, monkeypatch):
    """Frames that no +-W running max can see stop early; the smoothed zoom is bit-identical to the one from
    every frame bisected to the end, and the stopped frames' values are feasible upper bounds."""
    import fwstab.warp.zoom as zoom_mod

    fps, qv, q_rows = fisheye_flight
    evaluated = []
    crop_inside = zoom_mod.crop_inside

    def counting(camera, zoom, q_virtual, *a, **k):
        evaluated.append(len(q_virtual))
        return crop_inside(camera, zoom, q_virtual, *a, **k)

    monkeypatch.setattr(zoom_mod, "crop_inside", counting)
    full, _ = required_zoom(FISH, qv, q_rows)
    n_full, evaluated[:] = sum(evaluated), []
    W = 30
    part, _ = required_zoom(FISH, qv, q_rows, decisive_window=W)
    n_part = sum(evaluated)
    np.testing.assert_array_equal(smooth_zoom(part, fps, W / fps), smooth_zoom(full, fps, W / fps))
    assert np.all(part >= full) and (part > full).sum() > len(full) // 4  # many frames stopped early
    print(f"evaluated {n_part} of {n_full} frame-steps; {(part > full).sum()} of {len(full)} frames stopped early")
    assert n_part < 0.6 * n_full
    az = AdaptiveZoom(smoothing_s=W / fps)
    np.testing.assert_array_equal(az(FISH, qv, q_rows, fps=fps).zoom, smooth_zoom(full, fps, W / fps))
    # the stopped frames' values keep their crop inside (feasible upper bounds)
    stopped = part > full
    assert _outside_px(FISH, _map(FISH, part, qv, q_rows, 160, 90, 32))[stopped].max() < 1e-6


def test_zoom_configs_instantiate_and_run(fisheye_flight):
    fps, qv, q_rows = fisheye_flight
    fz = instantiate(OmegaConf.load(CONF / "warp" / "zoom" / "fixed.yaml"))
    assert isinstance(fz, FixedZoom) and fz.zoom == pytest.approx(1 / 0.85)
    fixed = fz(FISH, qv, q_rows, fps=fps)
    np.testing.assert_allclose(fixed.zoom, 1 / 0.85)
    assert fixed.required is None and not fixed.infeasible.any()
    az = instantiate(OmegaConf.load(CONF / "warp" / "zoom" / "adaptive.yaml"))
    assert isinstance(az, AdaptiveZoom)
    got = az(FISH, qv[:60], q_rows[:60], fps=fps)
    z = got.zoom
    assert z.shape == (60,) and np.all(z >= got.required) and not got.infeasible.any()
    np.testing.assert_allclose(z, adaptive_zoom(FISH, qv[:60], q_rows[:60], fps=fps))


def test_rolling_shutter_rows_change_the_requirement():
    """A fast yaw during the readout skews the frame: the rows' orientations count, not just the mid row."""
    n, H = 2, 90
    rows = np.linspace(0, H - 1, 5)
    rate = math.radians(300.0)  # rad/s about y, readout 10 ms: 3 deg over the frame
    r = np.zeros((n, 5, 3))
    r[..., 1] = rate * (rows / H - 0.5) * 0.01
    q_rows = qexp(r)
    z_rs, _ = required_zoom(PIN, np.tile(ID, (n, 1)), q_rows)
    z_gs, _ = required_zoom(PIN, np.tile(ID, (n, 1)), _still(n))
    assert z_gs[0] == 1.0 and z_rs[0] > 1.01
    # same as an explicit mid-row-relative version built with qmul (sanity of the quaternion inputs)
    q_rows2 = qmul(np.tile(ID, (n, 5, 1)), q_rows)
    np.testing.assert_allclose(required_zoom(PIN, np.tile(ID, (n, 1)), q_rows2)[0], z_rs)


def test_the_adaptive_zoom_names_its_infeasible_frames():
    """Frames 3-5 turned 15 deg away from the real camera need more than max_zoom=1.05; the policy says
    which; a max_zoom below min_zoom is one error line."""
    from fwstab.errors import InputError
    from fwstab.geometry.camera import PinholeCamera
    from fwstab.geometry.rotations import qexp
    from fwstab.warp.zoom import AdaptiveZoom

    cam = PinholeCamera(160, 90, 100.0, 100.0, 79.5, 44.5)
    n = 10
    q_rows = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (n, 3, 1))
    qv = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (n, 1))
    qv[3:6] = qexp([0.0, np.deg2rad(15.0), 0.0])
    got = AdaptiveZoom(max_zoom=1.05, smoothing_s=0.0)(cam, qv, q_rows, fps=30.0)
    assert got.infeasible.sum() == 3 and got.infeasible_frames.tolist() == [3, 4, 5]
    with pytest.raises(InputError, match="max_zoom"):
        AdaptiveZoom(max_zoom=0.9)

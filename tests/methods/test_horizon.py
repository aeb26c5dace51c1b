"""Horizon lock (fwstab.methods.horizon, fwstab.imu.gravity): a known roll is removed by horizon_lock=1 and
half-removed by 0.5; gravity from a tilted still IMU; a method without an IMU is refused in one line."""

from __future__ import annotations

import numpy as np
import pytest

from fwstab.errors import InputError
from fwstab.geometry.rotations import qconj, qexp, qmul
from fwstab.imu.data import ImuData
from fwstab.imu.gravity import gravity_in_camera, roll_pitch_to_gravity
from fwstab.methods.horizon import check_lock, level_path
from fwstab.methods.smoother import SmootherMethod
from fwstab.smoothing.none import None_
from fwstab.stabilize.options import StabilizeOptions


def _down_in(q: np.ndarray, g_world: np.ndarray) -> np.ndarray:
    p = np.concatenate([np.zeros((len(q), 1)), g_world], 1)
    return qmul(qmul(qconj(q), p), q)[:, 1:]


def _camera(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """quat_from_euler's order, R = Ry(yaw) Rx(pitch) Rz(roll)."""
    return qmul(qexp([0.0, yaw, 0.0]), qmul(qexp([pitch, 0.0, 0.0]), qexp([0.0, 0.0, roll])))[None]


@pytest.mark.parametrize("lock", [1.0, 0.5, 0.0])
def test_a_known_roll_is_removed_by_the_lock_share(lock):
    g = np.array([[0.0, 1.0, 0.0]])  # world down = +y
    roll = np.deg2rad(12.0)
    q = _camera(np.deg2rad(30.0), np.deg2rad(-8.0), roll)
    r0, p0 = roll_pitch_to_gravity(_down_in(q, g))
    assert np.degrees(r0[0]) == pytest.approx(12.0, abs=1e-6)
    out = level_path(q, g, lock)
    r1, p1 = roll_pitch_to_gravity(_down_in(out, g))
    assert np.degrees(r1[0]) == pytest.approx(12.0 * (1 - lock), abs=1e-6)
    assert np.degrees(p1[0]) == pytest.approx(np.degrees(p0[0]), abs=1e-6)  # pitch untouched


def test_pitch_lock_levels_the_optical_axis():
    g = np.array([[0.0, 1.0, 0.0]])
    q = _camera(0.3, np.deg2rad(10.0), np.deg2rad(5.0))
    out = level_path(q, g, 1.0, 1.0)
    r, p = roll_pitch_to_gravity(_down_in(out, g))
    assert abs(np.degrees(r[0])) < 1e-6 and abs(np.degrees(p[0])) < 1e-6


def test_gravity_from_a_tilted_still_imu():
    t = np.arange(0, 4.0, 0.002)
    roll = np.deg2rad(20.0)
    down = np.array([np.sin(roll), np.cos(roll), 0.0])  # gravity seen by a camera rolled by 20 deg
    acc = np.tile(-9.81 * down, (len(t), 1))  # specific force points up
    imu = ImuData(t, np.zeros((len(t), 3)), acc)
    g = gravity_in_camera(imu, np.array([3.5, 3.9]))
    assert np.degrees(np.arccos(np.clip(g @ down, -1, 1))).max() < 0.5


def test_no_accelerometer_is_one_line():
    t = np.arange(0, 1.0, 0.01)
    with pytest.raises(InputError, match="accelerometer"):
        gravity_in_camera(ImuData(t, np.zeros((len(t), 3))), t)


def test_a_method_without_an_imu_and_bad_values_are_refused():
    import importlib.resources

    from omegaconf import OmegaConf

    from fwstab.methods import build_method

    flow_only = build_method(OmegaConf.load(importlib.resources.files("fwstab.conf") / "method" / "flow_only.yaml"))
    with pytest.raises(InputError, match=r"need an IMU .* method FlowOnly has none"):
        check_lock(flow_only, 1.0, 0.0)
    check_lock(flow_only, 0.0, 0.0)  # no lock asked: fine
    check_lock(SmootherMethod(None_()), 1.0, 0.5)  # an IMU method: fine
    with pytest.raises(InputError, match=r"horizon_lock must be in \[0, 1\], got 1.5"):
        StabilizeOptions(horizon_lock=1.5)
    with pytest.raises(InputError, match=r"pitch_lock must be in \[0, 1\], got -0.1"):
        StabilizeOptions(pitch_lock=-0.1)


def test_the_lock_on_a_clip_turns_the_virtual_camera_about_its_optical_axis_only(synthetic_clip):
    """On a synthetic roll clip (accelerometer with gravity): the locked plan differs from the plain one by a
    rotation about the camera z axis, and its roll against the estimated gravity is gone."""
    from fwstab.data.source import load_source
    from fwstab.geometry.rotations import qlog
    from fwstab.methods import PlanContext
    from fwstab.methods.horizon import lock_horizon, mid_row_real
    from fwstab.smoothing.gyroflow_default import GyroflowDefault
    from fwstab.synth.generate import ClipSpec, VideoConfig

    d = synthetic_clip(ClipSpec("roll", 21, VideoConfig(width=160, height=90, fps=30.0, duration_s=1.0)))
    src = load_source(d, time_offset=0.0)
    ctx = PlanContext(src, (0, src.n_frames), np.linspace(0.0, 89.0, 9))
    plan = SmootherMethod(GyroflowDefault()).plan(ctx)
    locked = lock_horizon(plan, ctx, 1.0)
    r = qlog(qmul(qconj(plan.q_virtual), locked.q_virtual))
    assert np.abs(r[:, :2]).max() < 1e-9 and np.abs(r[:, 2]).max() > np.deg2rad(2.0)
    g_cam = gravity_in_camera(src.imu, plan.t - src.time_offset)
    g_world = _rotate_by(mid_row_real(plan.q_rows, ctx.rows, 90), g_cam)
    roll0, _ = roll_pitch_to_gravity(_down_in(plan.q_virtual, g_world))
    roll1, _ = roll_pitch_to_gravity(_down_in(locked.q_virtual, g_world))
    assert np.abs(roll1).max() < 1e-9 < np.deg2rad(2.0) < np.abs(roll0).max()


def _rotate_by(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    p = np.concatenate([np.zeros((len(v), 1)), v], 1)
    return qmul(qmul(q, p), qconj(q))[:, 1:]

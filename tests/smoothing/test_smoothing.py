"""Classical virtual-camera methods (SPEC 9) on analytic flights and a synthetic clip, with real numbers.

Jitter metric (SPEC 7, ground-truth metrics): the body-frame angular velocity between consecutive frames,
high-passed by a zero-phase 4th-order Butterworth at 1.5 Hz (the flapping is 3-12 Hz, the intended
maneuvers below ~0.5 Hz), RMS over the clip less 1 s at each end (where a forward/backward smoother
necessarily follows its input more), attenuation in dB = 20 log10(RMS in / RMS out).
"""

from __future__ import annotations

import importlib.resources
import math

import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf
from scipy.signal import butter, sosfiltfilt

from fwstab.data import Clip
from fwstab.geometry.quaternion import quat_exp, quat_log, quat_mul, quat_slerp
from fwstab.geometry.rolling_shutter import mid_row_time
from fwstab.geometry.rotations import body_rates, qangle_between, qconj, qexp, qlog, qmul, relative_to_real
from fwstab.methods.flow_only import FlowOnly
from fwstab.smoothing import Fixed, GyroflowDefault, None_, Plain3D
from fwstab.smoothing.base import alpha_from_tau, as_path, axis_pass, slerp_pass, step_dt
from fwstab.smoothing.flow_only import flow_row_orientations, integrate_rotations
from fwstab.smoothing.plots import path_angles, path_plot
from fwstab.synth.flight import FlightConfig, FlightModel
from fwstab.synth.generate import ClipSpec, VideoConfig

torch.set_num_threads(1)

FPS = 60.0
CONF = importlib.resources.files("fwstab.conf")


def _times(n: int, fps: float = FPS) -> np.ndarray:
    return np.arange(n) / fps + 0.005  # mid-row times of a 10 ms readout


def hp_rms(t: np.ndarray, q: np.ndarray, fc: float = 1.5, trim_s: float = 1.0) -> float:
    """RMS (rad/s) of the high-passed body-frame angular velocity (module docstring)."""
    fs = 1.0 / float(np.median(np.diff(t)))
    w = body_rates(t, q)
    hp = sosfiltfilt(butter(4, fc, "high", fs=fs, output="sos"), w, axis=0)
    k = int(round(trim_s * fs))
    return float(np.sqrt(np.mean(hp[k : len(hp) - k] ** 2)))


def attenuation_db(t, q_in, q_out) -> float:
    return 20.0 * math.log10(hp_rms(t, q_in) / hp_rms(t, q_out))


def rms_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.sqrt(np.mean(qangle_between(a, b) ** 2))))


def _yaw_path(yaw: np.ndarray) -> np.ndarray:
    r = np.zeros((len(yaw), 3))
    r[:, 1] = yaw
    return qexp(r)


def _random_quats(n: int, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


# ------------------------------------------------------------------------------------ numpy helpers


def test_numpy_quaternion_helpers_match_the_torch_ones():
    a, b = _random_quats(64, 1), _random_quats(64, 2)
    r = np.random.default_rng(3).normal(scale=1.0, size=(64, 3))
    ta, tb, tr = (torch.as_tensor(x) for x in (a, b, r))
    np.testing.assert_allclose(qmul(a, b), quat_mul(ta, tb).numpy(), atol=1e-14)
    np.testing.assert_allclose(qexp(r), quat_exp(tr).numpy(), atol=1e-14)
    np.testing.assert_allclose(qlog(a), quat_log(ta).numpy(), atol=1e-12)
    np.testing.assert_allclose(qexp(np.zeros((1, 3))), [[1, 0, 0, 0]], atol=0)


@pytest.mark.parametrize("scale", [1e-12, 1e-7, 1e-3, 0.3, 2.5])
def test_closed_form_slerp_step_matches_quat_slerp(scale):
    rng = np.random.default_rng(4)
    a = _random_quats(40, 5)
    b = qmul(a, qexp(rng.normal(size=(40, 3)) * scale))
    b[::3] *= -1.0  # the other hemisphere: same rotation
    alpha = rng.uniform(0, 1, size=40)
    for k in range(40):
        got = slerp_pass(np.stack([a[k], b[k]]), np.array([0.0, alpha[k]]))[1]
        want = quat_slerp(torch.as_tensor(a[k]), torch.as_tensor(b[k]), float(alpha[k])).numpy()
        assert qangle_between(got[None], want[None])[0] < 1e-9
        assert abs(np.linalg.norm(got) - 1) < 1e-14


def test_per_axis_pass_with_equal_weights_is_slerp():
    q = qmul(_random_quats(1, 8), qexp(np.random.default_rng(9).normal(scale=0.2, size=(200, 3))))
    a = np.random.default_rng(10).uniform(0, 1, 200)
    for reverse in (False, True):
        got = axis_pass(q, np.repeat(a[:, None], 3, 1), reverse)
        assert np.max(qangle_between(got, slerp_pass(q, a, reverse))) < 1e-9


def test_path_validation():
    t, q = _times(10), _random_quats(10)
    with pytest.raises(ValueError, match="increasing"):
        as_path(t[::-1], q)
    with pytest.raises(ValueError, match="samples"):
        as_path(t[:5], q)
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        as_path(t, q[:, :3])
    # normalised and sign-continuous output
    qq = q.copy()
    qq[3] *= -2.0
    _, out = as_path(t, qq)
    assert np.all(np.einsum("ij,ij->i", out[1:], out[:-1]) >= 0)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-15)


# ------------------------------------------------------------------------------ trivial smoothers


def test_identity_returns_the_input():
    fm = FlightModel("architecture", FlightConfig(), np.random.default_rng(0), 3.0)
    t = _times(120)
    q = fm.true(t)
    out = None_().smooth(t, q)
    np.testing.assert_allclose(out, q, atol=1e-15)
    np.testing.assert_allclose(None_().corrections(t, q), np.tile([1.0, 0, 0, 0], (120, 1)), atol=1e-15)


def test_fixed_holds_exactly_one_orientation():
    fm = FlightModel("pan", FlightConfig(), np.random.default_rng(1), 3.0)
    t = _times(150)
    q = fm.true(t)
    out = Fixed().smooth(t, q)
    assert np.array_equal(out, np.repeat(out[:1], len(out), axis=0))  # bit-exact constant
    assert qangle_between(out[:1], q[:1])[0] < 1e-12
    last = Fixed(frame=-1).smooth(t, q)
    assert np.array_equal(last, np.repeat(last[:1], len(last), axis=0))
    assert qangle_between(last[:1], q[-1:])[0] < 1e-12
    ref = np.array([2.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(Fixed(reference=ref).smooth(t, q), np.tile([1.0, 0, 0, 0], (150, 1)))
    with pytest.raises(ValueError):
        Fixed(frame=500).smooth(t, q)
    with pytest.raises(ValueError):
        Fixed(reference=[0, 0, 0, 0])


# ---------------------------------------------------------------------------- Plain 3D: time constant


def test_plain3d_forward_pass_reaches_63_percent_after_one_time_constant():
    tau = 0.25
    n, k0 = 240, 60
    t = _times(n)
    step = math.radians(10.0)
    yaw = np.where(np.arange(n) >= k0, step, 0.0)
    fwd = Plain3D(tau).forward(t, _yaw_path(yaw))
    y = qlog(fwd)[:, 1] / step
    # the input reaches the step at frame k0; one time constant later (15 frames at 60 fps):
    k = k0 - 1 + int(round(tau * FPS))
    assert y[k] == pytest.approx(1 - math.exp(-1), abs=1e-9)
    assert np.all(y[:k0] == 0.0)
    # and the exponential all the way: y_{k0-1+j} = 1 - (1 - α)^j
    a = float(alpha_from_tau(1 / FPS, tau))
    j = np.arange(1, 100)
    np.testing.assert_allclose(y[k0 - 1 + j], 1 - (1 - a) ** j, atol=1e-9)


def test_plain3d_forward_backward_is_symmetric_and_zero_phase():
    tau = 0.25
    n, k0 = 600, 300
    t = _times(n)
    step = math.radians(10.0)
    yaw = np.where(np.arange(n) >= k0, step, 0.0)
    y = qlog(Plain3D(tau).smooth(t, _yaw_path(yaw)))[:, 1] / step
    j = np.arange(0, 120)
    # kernel ∝ (1-α)^|n| is symmetric about 0: y(k0 + j) + y(k0 - 1 - j) = 1 (away from the clip's ends)
    np.testing.assert_allclose(y[k0 + j] + y[k0 - 1 - j], 1.0, atol=1e-6)
    assert 0.5 < y[k0] < 0.55 and 0.45 < y[k0 - 1] < 0.5  # no lag: half way at the step
    # the same for a sinusoid: forward+backward has no phase shift (peak of the output at the peak of input)
    f = 1.0
    yaw2 = np.radians(5.0) * np.sin(2 * np.pi * f * t)
    out = qlog(Plain3D(tau).smooth(t, _yaw_path(yaw2)))[:, 1]
    mid = slice(120, 480)
    c = np.correlate(out[mid] - out[mid].mean(), yaw2[mid] - yaw2[mid].mean(), "full")
    assert abs(int(np.argmax(c)) - (len(yaw2[mid]) - 1)) == 0
    gain = np.std(out[mid]) / np.std(yaw2[mid])
    assert gain == pytest.approx(1.0 / (1.0 + (2 * np.pi * f * tau) ** 2), rel=0.05)  # two first-order passes


def test_plain3d_zero_time_constant_is_identity_and_alpha_from_dt():
    t = _times(50)
    q = _random_quats(50)
    np.testing.assert_allclose(Plain3D(0.0).smooth(t, q), as_path(t, q)[1])
    # non-uniform frame times: each step uses its own Δt
    t2 = np.cumsum(np.r_[0.0, np.random.default_rng(0).uniform(0.01, 0.03, 49)])
    np.testing.assert_allclose(step_dt(t2)[1:], np.diff(t2))
    np.testing.assert_allclose(step_dt(t2, reverse=True)[:-1], np.diff(t2))
    assert Plain3D(0.25).smooth(t2, q).shape == (50, 4)


# --------------------------------------------------------------------- jitter and intended path (flight)


FLAP_CATEGORIES = ("architecture", "sky", "open_space", "pan")


@pytest.fixture(scope="module")
def flights():
    """Noise-free 10 s paths (true = intended ⊗ flapping + turbulence + gusts) from the flight model."""
    t = _times(600)
    out = []
    for cat in FLAP_CATEGORIES:
        for seed in range(4):
            fm = FlightModel(cat, FlightConfig(), np.random.default_rng(seed), 11.0)
            out.append((cat, seed, fm, t, fm.true(t), fm.intended(t)))
    return out


@pytest.mark.parametrize("smoother", [GyroflowDefault(), Plain3D(0.25)], ids=["gyroflow_default", "plain3d"])
def test_smoothers_attenuate_flapping_and_stay_near_the_intended_path(flights, smoother):
    """Measured over these 16 flights (default flight config: wing beat 3-12 Hz, 1-8 deg): attenuation
    gyroflow_default 24-54 dB, plain3d 33-44 dB; RMS angle to the intended path 0.6-1.9 deg (gyroflow_default)
    and 0.6-1.4 deg (plain3d) against 1.6-7.1 deg for the real path, i.e. 0.2-0.8x of it. The residual is the
    low-frequency part of the disturbance (turbulence down to 0.3 Hz, 0.2-0.6 s gusts) that no smoother can
    tell from intended motion, plus lag on the maneuvers. Bounds: >= 10 dB, <= 2.5 deg and <= 0.85x the
    real path's. (The "roll" category, 30-60 deg rolls in 2.5-5 s, is excluded: there both smoothers lag the
    maneuver by several degrees.)"""
    for cat, seed, _, t, q, qi in flights:
        v = smoother.smooth(t, q)
        att = attenuation_db(t, q, v)
        e_v, e_q = rms_deg(v, qi), rms_deg(q, qi)
        print(f"{smoother.name} {cat} seed {seed}: {att:.1f} dB, to intended {e_v:.2f} deg (real {e_q:.2f})")
        assert att >= 10.0, (cat, seed, att)
        assert e_v <= 2.5 and e_v <= 0.85 * e_q, (cat, seed, e_v, e_q)


def test_smoothers_are_invariant_to_the_world_frame(flights):
    """Left-multiplying the whole path by a constant rotation moves the virtual path with it (slerp, speeds
    and distances are left-invariant): the correction relative to the real camera does not change. This is
    what makes the flow-only method's arbitrary, drifting world frame harmless."""
    _, _, _, t, q, _ = flights[0]
    g = qexp(np.array([0.3, -1.2, 0.7]))
    for sm in (GyroflowDefault(), GyroflowDefault(per_axis=True), Plain3D(), Fixed()):
        a = sm.corrections(t, q)
        b = sm.corrections(t, qmul(g[None], q))
        assert np.max(qangle_between(a, b)) < 1e-9, sm


def test_gyroflow_time_constant_moves_from_1s_to_0_1s_with_speed():
    gd = GyroflowDefault()
    assert float(gd.max_velocity()[0]) == pytest.approx(125.0)  # 500 * 0.5, halved by the second pass
    tau = gd.effective_time_constant(np.array([0.0, 125.0, 250.0]))
    assert tau[0] == pytest.approx(1.0, rel=1e-9)
    assert tau[1] == pytest.approx(0.1, rel=1e-9)
    assert tau[2] < 0.06  # extrapolated above the max velocity
    assert GyroflowDefault(second_pass=False).max_velocity()[0] == pytest.approx(250.0)


def test_gyroflow_follows_fast_pans_better_than_1s_and_smooths_slow_motion_more_than_0_1s():
    n = 600
    t = _times(n)
    rng = np.random.default_rng(7)
    # (a) a fast pan: 120 deg in 1 s (smooth-step, peak 225 deg/s), noise-free; the real path is the ideal
    x = np.clip((t - 4.0) / 1.0, 0, 1)
    fast = _yaw_path(np.radians(120.0) * x**3 * (10 - 15 * x + 6 * x * x))
    lag_gd = rms_deg(GyroflowDefault().smooth(t, fast), fast)
    lag_1s = rms_deg(Plain3D(1.0).smooth(t, fast), fast)
    print(f"fast pan: RMS deviation gyroflow_default {lag_gd:.2f} deg, plain3d(1 s) {lag_1s:.2f} deg")
    assert lag_gd < 0.5 * lag_1s
    # (b) slow motion: a 10 deg/s pan with 0.3 deg of 6 Hz jitter (+ a little broadband)
    yaw = np.radians(10.0) * t + np.radians(0.3) * np.sin(2 * np.pi * 6.0 * t) + rng.normal(0, 2e-4, n)
    slow = _yaw_path(yaw)
    a_gd = attenuation_db(t, slow, GyroflowDefault().smooth(t, slow))
    a_01 = attenuation_db(t, slow, Plain3D(0.1).smooth(t, slow))
    print(f"slow motion: attenuation gyroflow_default {a_gd:.1f} dB, plain3d(0.1 s) {a_01:.1f} dB")
    assert a_gd > a_01 + 6.0


def test_gyroflow_variants_and_degenerate_paths():
    t = _times(300)
    fm = FlightModel("sky", FlightConfig(), np.random.default_rng(3), 6.0)
    q = fm.true(t)
    for gd in (
        GyroflowDefault(per_axis=True),
        GyroflowDefault(second_pass=False),
        GyroflowDefault(smoothness=1),
    ):
        v = gd.smooth(t, q)
        assert v.shape == q.shape and np.all(np.isfinite(v))
        assert attenuation_db(t, q, v) > 10.0, gd
    # a perfectly still path stays still (no division by a zero maximum distance)
    still = np.tile(q[:1], (300, 1))
    np.testing.assert_allclose(GyroflowDefault().smooth(t, still), still, atol=1e-15)
    assert GyroflowDefault().smooth(t[:1], q[:1]).shape == (1, 4)
    with pytest.raises(ValueError):
        GyroflowDefault(smoothness=0)


# --------------------------------------------------------------------------- synthetic clip, flow-only


@pytest.fixture(scope="module")
def clip(synthetic_clip) -> Clip:
    return Clip.load(synthetic_clip(ClipSpec("pan", 3, VideoConfig(width=160, height=90, fps=60.0, duration_s=3.0))))


def _clip_truth(clip: Clip) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ft = clip.frame_times()
    t = mid_row_time(ft.t_start, clip.camera.height, clip.meta.readout)
    gt = clip.gt()
    return t, gt.true_track().at(t), gt.intended_track().at(t)


def test_gyro_smoothers_on_a_synthetic_clip(clip):
    """The clip's own pipeline: gyro integrated (true offset), sampled at the frames' mid-row times. The
    output camera in the true world is ``q_true ⊗ Δ`` (the warp applies the correction to the real camera).
    Measured: gyroflow_default ~37 dB, plain3d ~33 dB; the corrections from the noisy, biased gyro differ from
    those computed on the true path by 0.16 deg (gyroflow_default) and 0.24 deg (plain3d; the gyro bias
    integrated over the clip), bound 0.3 deg. (A 3 s "pan" clip is too short to judge the distance to
    the intended path: the ends of a forward/backward smoother follow the input; see the flight tests.)"""
    t, q_true, qi = _clip_truth(clip)
    track = clip.orientation_track(time_offset=clip.gt().time_offset)
    q_imu = track.at(t)
    for sm in (GyroflowDefault(), Plain3D()):
        d_imu = sm.corrections(t, q_imu)  # frame-free: the gyro path starts at identity
        out = qmul(q_true, d_imu)
        att = attenuation_db(t, q_true, out)
        dev = float(np.degrees(qangle_between(d_imu, sm.corrections(t, q_true)).max()))
        print(
            f"{sm.name} on the clip (gyro path): {att:.1f} dB, corrections vs true-path ones {dev:.3f} deg; "
            f"to intended {rms_deg(out, qi):.2f} deg (real {rms_deg(q_true, qi):.2f})"
        )
        assert att >= 10.0
        assert dev < 0.3


def test_flow_only_smooths_a_clip_without_its_imu(clip):
    """Measured on this clip (160x90, pan, seed 3): flow rotation error median ~0.08 deg per frame, the
    flow-integrated path drifts ~1.5 deg from the truth in 3 s, and the output (true camera ⊗ correction)
    has ~25 dB less high-passed angular velocity than the input; bound >= 10 dB."""
    fo = instantiate(OmegaConf.load(CONF / "method" / "flow_only.yaml"))
    assert isinstance(fo, FlowOnly) and fo.uses_imu is False
    t, q_true, _ = _clip_truth(clip)
    path = fo.run(clip)
    n = len(t)
    assert path.rotvecs.shape == (n - 1, 3) and path.q_flow.shape == path.q_virtual.shape == (n, 4)
    rel_true = qmul(qconj(q_true[:-1]), q_true[1:])
    err = np.degrees(qangle_between(qexp(path.rotvecs), rel_true))
    drift = float(np.degrees(qangle_between(path.q_flow[-1:], qmul(qconj(q_true[:1]), q_true[-1:]))[0]))
    out = qmul(q_true, path.corrections)
    att = attenuation_db(t, q_true, out)
    att_flow = attenuation_db(t, path.q_flow, path.q_virtual)
    print(
        f"flow only: rotation error median {np.median(err):.3f} deg, drift {drift:.2f} deg, "
        f"output attenuation {att:.1f} dB (of the flow path itself {att_flow:.1f} dB)"
    )
    assert np.median(err) < 0.3
    assert att >= 10.0 and att_flow >= 10.0
    # corrections are small rotations (the virtual camera stays near the real one)
    assert np.degrees(qangle_between(path.corrections, np.array([[1.0, 0, 0, 0]]))).max() < 10.0
    # the warp inputs: Δ and the rows about the mid row (identity at the mid row)
    H, ro = clip.camera.height, clip.meta.readout
    qv, rows = path.warp_inputs(H, ro, rows=np.array([0.0, (H - 1) / 2.0, H - 1.0]))
    assert qv.shape == (n, 4) and rows.shape == (n, 3, 4)
    np.testing.assert_allclose(rows[:, 1], np.tile([1.0, 0, 0, 0], (n, 1)), atol=1e-15)
    # against the truth: the row rotation over the readout matches the true one to a fraction of its size
    true_rows = clip.gt().true_track().per_frame_rows(clip.frame_times().t_start, H, ro, np.array([0.0, H - 1.0]))
    rs_true = qangle_between(true_rows[:, 1], true_rows[:, 0])
    rs_flow = qangle_between(rows[:, 2], rows[:, 0])
    assert np.median(np.abs(rs_flow - rs_true)) < 0.25 * np.median(rs_true)


def test_flow_only_with_exact_rotations_equals_the_gyro_method():
    fm = FlightModel("architecture", FlightConfig(), np.random.default_rng(2), 6.0)
    t = _times(300)
    q = fm.true(t)
    rot = qlog(qmul(qconj(q[:-1]), q[1:]))
    q_int = integrate_rotations(rot)
    assert np.max(qangle_between(qmul(qconj(q[:1]), q), q_int)) < 1e-9
    d_flow = FlowOnly(inner=Plain3D()).corrections_from_rotations(t, rot)
    d_gyro = Plain3D().corrections(t, q)
    assert np.max(qangle_between(d_flow, d_gyro)) < 1e-9
    with pytest.raises(ValueError):
        FlowOnly().path(t, rot[:-1])
    # global shutter: the rows are all the mid row
    assert np.array_equal(flow_row_orientations(t, rot, 90, 0.0, np.arange(3.0))[..., 0], np.ones((300, 3)))


# ------------------------------------------------------------------------------------------------ plot


def test_path_plot_writes_a_png_atomically(tmp_path, flights):
    _, _, _, t, q, qi = flights[0]
    v = GyroflowDefault().smooth(t, q)
    out = tmp_path / "path.png"
    path_plot(out, t, q, v, qi)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["path.png"]
    path_plot(tmp_path / "p2.png", t, q, v)  # without the intended path
    # the plotted angles: rotation-vector components relative to the first real frame, in degrees
    ang = path_angles(q[0], qmul(q[:1], _yaw_path(np.radians([0.0, 10.0]))))
    np.testing.assert_allclose(ang, [[0, 0, 0], [0, 10, 0]], atol=1e-9)
    np.testing.assert_allclose(relative_to_real(q, q), np.tile([1.0, 0, 0, 0], (len(q), 1)), atol=1e-15)

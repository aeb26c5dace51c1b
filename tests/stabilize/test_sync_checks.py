"""The time and axis model checked against the video: gyro units and scale, a declared orientation, an output
that shakes more than its input (constructed rotations with known answers, and one synthetic clip)."""

from __future__ import annotations

import numpy as np
import pytest

from fwstab.errors import InputError
from fwstab.geometry.rotations import qexp, qmul, sign_continuous
from fwstab.imu.data import ImuData
from fwstab.stabilize.sync_checks import declared_orientation, eis_check, rotation_tracking, shake_check, units_problem

FPS, RATE = 30.0, 400.0


def _motion(seconds: float = 4.0):
    """A gyro log of a shaking camera (body rates, rad/s) and its frame pairs' true rotations."""
    t = np.arange(0.0, seconds, 1.0 / RATE)
    w = np.stack([0.8 * np.sin(2 * np.pi * 1.3 * t), 0.5 * np.cos(2 * np.pi * 0.7 * t), 0.3 * np.sin(5 * t)], 1)
    imu = ImuData(t, w)
    s_a = np.arange(0.2, seconds - 0.3, 1.0 / FPS)
    s_b = s_a + 1.0 / FPS
    mid = 0.5 * (s_a + s_b)
    rv = np.stack([np.interp(mid, t, w[:, i]) for i in range(3)], 1) / FPS  # small-angle: rate x dt
    return imu, s_a, s_b, rv


def test_units_and_scale_mistakes_are_named():
    imu, s_a, s_b, rv = _motion()
    assert units_problem(imu, s_a, s_b, rv, 0.0) is None
    deg = ImuData(imu.t, np.degrees(imu.gyro))
    assert "deg/s given as rad/s?" in units_problem(deg, s_a, s_b, rv, 0.0)
    rad = ImuData(imu.t, np.radians(imu.gyro))
    assert "rad/s given as deg/s?" in units_problem(rad, s_a, s_b, rv, 0.0)
    tiny = ImuData(imu.t, imu.gyro * 1e-9)
    assert "the gyro hardly turns" in units_problem(tiny, s_a, s_b, rv, 0.0)
    assert units_problem(imu, s_a, s_b, rv * 1e-6, 0.0) is None  # a still video: nothing to judge


def test_a_declared_orientation_is_verified_against_the_24():
    imu, s_a, s_b, rv = _motion()
    # the log's raw axes: y and x swapped with x negated relative to the camera (a board turned about z)
    raw = ImuData(imu.t, np.stack([imu.gyro[:, 1], -imu.gyro[:, 0], imu.gyro[:, 2]], 1))
    truth = next(o for o in _orientations() if np.allclose(raw.oriented(o).gyro, imu.gyro))
    said, fits = declared_orientation(raw, truth, s_a, s_b, rv, "log.gcsv")
    assert said is None and fits[0].orientation == truth
    with pytest.raises(InputError, match=rf"^log.gcsv: {truth} fits the video far better .* pass orientation={truth}"):
        declared_orientation(raw, "XYZ", s_a, s_b, rv, "log.gcsv")


def _orientations():
    from fwstab.imu.axes import all_orientations

    return all_orientations(proper_only=True)


def _path(rv: np.ndarray) -> np.ndarray:
    q = [np.array([1.0, 0, 0, 0])]
    for r in rv:
        q.append(qmul(q[-1], qexp(r)))
    return sign_continuous(np.array(q))


def test_an_output_that_shakes_more_than_its_input_is_said():
    rng = np.random.default_rng(0)
    n = 120
    rv = np.zeros((n - 1, 3))
    rv[:, 1] = 0.01 + 0.004 * np.sin(np.arange(n - 1) * 2.1)  # a pan with shake
    q_real = _path(rv)
    smooth = _path(np.tile([0.0, 0.01, 0.0], (n - 1, 1)))  # the pan without the shake
    frames = np.arange(10, 10 + n - 1)
    assert shake_check(frames, rv, q_real, smooth, 10) is None
    worse = _path(rv + rng.normal(0.0, 0.01, rv.shape))  # a correction adding its own noise
    said = shake_check(frames, rv, q_real, worse, 10)
    assert said is not None and said.startswith("the output shakes more than its input")
    assert shake_check(frames[:10], rv[:10], q_real, worse, 10) is None  # too few pairs to judge


@pytest.mark.parametrize(
    ("readout", "interval", "used", "said"),
    [
        (0.01928, (0.0178, 0.0210), 0.01928, "readout unknown: fitted"),  # a band narrow against 33 ms: taken
        (0.01823, (0.0014, 0.0334), 0.01823, "readout unknown; the fit is broad"),  # broad: its best, with a warning
        (0.0500, (0.0014, 0.0900), None, "readout unknown; the fit is unclear"),  # longer than a frame: kept
    ],
)
def test_an_unknown_readout_is_taken_from_the_joint_fit(monkeypatch, synthetic_clip, readout, interval, used, said):
    from dataclasses import replace

    from fwstab.data.source import load_source
    from fwstab.motion.readout import ReadoutResult
    from fwstab.stabilize import autosync
    from fwstab.synth.generate import ClipSpec, VideoConfig

    clip = synthetic_clip(ClipSpec("pan", 3, VideoConfig(width=160, height=90, fps=30.0, duration_s=0.5)))
    src = replace(load_source(clip), readout_known=False)
    fit = ReadoutResult(readout=readout, offset=-0.037, confidence=0.51, interval=interval, n_pairs=100)
    monkeypatch.setattr(autosync, "estimate_readout", lambda *a, **k: fit)
    notes: list[str] = []
    got, offset = autosync._fit_readout(src, (None, None), 0.0, False, notes)
    assert got.readout == pytest.approx(src.readout if used is None else used) and notes[0].startswith(said), notes
    assert offset == (0.0 if used is None else pytest.approx(-0.037))


def test_an_unknown_orientation_needs_a_clear_margin_or_stretches_that_agree(monkeypatch):
    """A clear best (cost at most half the runner-up's) is taken; a narrower one only when each stretch of the
    video picks it on its own; otherwise the refusal says what each stretch chose."""
    from fwstab.motion import orientation as O
    from fwstab.motion.sync import SyncResult

    imu, s_a, s_b, rv = _motion()

    def fits(costs):
        return [SyncResult(0.0, 0.9, c, 0.1, 100, orientation=o) for o, c in costs]

    monkeypatch.setattr(O, "estimate_orientation", lambda *a, **k: fits([("yXZ", 0.4), ("XYZ", 1.0)]))
    best, note = O.choose_orientation(imu, s_a, s_b, rv)
    assert best.orientation == "yXZ" and "fit cost 0.40" in note and "stretches" not in note
    calls = iter([fits([("yXZ", 0.7), ("XYZ", 1.0)])] + [fits([("yXZ", 0.5), ("XYZ", 1.0)])] * 3)
    monkeypatch.setattr(O, "estimate_orientation", lambda *a, **k: next(calls))
    best, note = O.choose_orientation(imu, s_a, s_b, rv)
    assert best.orientation == "yXZ" and "the best on each of 3 stretches" in note
    calls = iter([fits([("yXZ", 0.7), ("XYZ", 1.0)]), *[fits([(o, 0.5), ("ZYX", 1.0)]) for o in ("yXZ", "XYZ", "yXZ")]])
    monkeypatch.setattr(O, "estimate_orientation", lambda *a, **k: next(calls))
    with pytest.raises(InputError, match="the 3 stretches of the video chose yXZ, XYZ, yXZ"):
        O.choose_orientation(imu, s_a, s_b, rv, "gyro.csv")


def test_frames_held_still_are_refused_and_flow_that_sees_less_of_the_gyro_is_a_warning():
    imu, s_a, s_b, rv = _motion()
    rng = np.random.default_rng(3)
    ratio, r2 = rotation_tracking(imu, s_a, s_b, rv, 0.0)
    assert ratio == pytest.approx(1.0, abs=0.02) and r2 > 0.99
    notes: list[str] = []
    assert eis_check(imu, s_a, s_b, rv, 0.0, "v.mp4", False, notes) == pytest.approx(ratio) and notes == []
    # in-camera stabilized: the frames hold still, the flow sees a little noise unrelated to the gyro
    held = rng.normal(0.0, 3e-4, rv.shape)
    _, r2_held = rotation_tracking(imu, s_a, s_b, held, 0.0)
    assert r2_held < 0.1
    with pytest.raises(InputError, match=r"^v\.mp4: the video turns 0\.\d\dx .* looks stabilized in the camera"):
        eis_check(imu, s_a, s_b, held, 0.0, "v.mp4", False, notes)
    assert eis_check(imu, s_a, s_b, held, 0.0, "v.mp4", True, notes) < 0.35 and notes == []  # allow_eis
    # heavy compression: the flow measures 0.25 of every pair's rotation, pair by pair in step with the gyro
    weak = 0.25 * rv + rng.normal(0.0, 0.1 * np.abs(rv).mean(), rv.shape)
    ratio_weak, r2_weak = rotation_tracking(imu, s_a, s_b, weak, 0.0)
    assert 0.2 < ratio_weak < 0.3 and r2_weak > 0.6
    assert eis_check(imu, s_a, s_b, weak, 0.0, "v.mp4", False, notes) == pytest.approx(ratio_weak)
    assert len(notes) == 1 and f"turns {ratio_weak:.2f}x" in notes[0] and "in step with it" in notes[0]
    assert rotation_tracking(imu, s_a[:5], s_b[:5], rv[:5], 0.0) is None  # too few pairs to judge

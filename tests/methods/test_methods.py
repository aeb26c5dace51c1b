"""fwstab.methods: every conf/method/ file builds a Method (or the ExternalMethod vid.stab) whose options are
its smoother's; the IMU-smoother adapter; the plan of an IMU method on a clip; build_method's refusal."""

from __future__ import annotations

import importlib.resources

import numpy as np
import pytest
from omegaconf import OmegaConf

from fwstab.data.source import load_source
from fwstab.errors import InputError
from fwstab.geometry.rotations import qexp, qmul
from fwstab.methods import ExternalMethod, Method, PlanContext, build_method
from fwstab.methods.flow_only import FlowOnly
from fwstab.methods.smoother import SmootherMethod
from fwstab.smoothing import Fixed, GyroflowDefault, None_, Plain3D, Smoother
from fwstab.smoothing.lowpass import LowPass
from fwstab.synth.generate import ClipSpec, VideoConfig

CONF = importlib.resources.files("fwstab.conf")


def _times(n: int, fps: float = 60.0) -> np.ndarray:
    return np.arange(n) / fps + 0.005


def _random_quats(n: int, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.mark.parametrize(
    ("name", "cls"),
    [
        ("gyroflow_default", GyroflowDefault),
        ("plain3d", Plain3D),
        ("lowpass", LowPass),
        ("fixed", Fixed),
        ("none", None_),
        ("flow_only", GyroflowDefault),
    ],
)
def test_method_configs_instantiate(name, cls):
    m = build_method(OmegaConf.load(CONF / "method" / f"{name}.yaml"))
    assert isinstance(m, Method)
    # an IMU smoother behind the adapter, or flow_only's inner smoother
    sm = m.inner if isinstance(m, FlowOnly) else m.smoother
    assert isinstance(m, FlowOnly) != isinstance(m, SmootherMethod) and m.uses_imu == (not isinstance(m, FlowOnly))
    assert type(sm) is cls and isinstance(sm, Smoother)
    assert m.name == ("FlowOnly" if isinstance(m, FlowOnly) else sm.name)
    t = _times(30)
    q = _random_quats(1)
    q = qmul(q, qexp(np.linspace(0, 0.2, 30)[:, None] * np.array([[0.0, 1.0, 0.0]])))
    assert sm.smooth(t, q).shape == (30, 4)


def test_a_smoother_config_builds_the_smoother_behind_the_adapter():
    assert SmootherMethod(Plain3D(0.5)).smoother.time_constant == 0.5
    with pytest.raises(TypeError, match="needs a Smoother, got float"):
        SmootherMethod(0.5)
    m = build_method({"_target_": "fwstab.smoothing.plain3d.Plain3D", "time_constant": 0.5})
    assert isinstance(m, SmootherMethod) and isinstance(m.smoother, Plain3D) and m.smoother.time_constant == 0.5


@pytest.mark.parametrize("path", sorted((CONF / "method").glob("*.yaml")), ids=lambda p: p.stem)
def test_config_class_and_file_names_agree(path):
    """``method=<name>``: the target is ``<Name>`` (CamelCase; a keyword with PEP 8's trailing underscore) in a
    module named ``<name>`` (``fwstab/smoothing/<name>.py`` or ``fwstab/methods/<name>.py``)."""
    module, cls = OmegaConf.load(path)["_target_"].rsplit(".", 1)
    name = path.stem
    camel = {"plain3d": "Plain3D", "lowpass": "LowPass", "vidstab": "VidStab", "none": "None_"}.get(
        name, "".join(w.capitalize() for w in name.split("_"))
    )
    assert module.rsplit(".", 1)[-1] == name and module.split(".")[1] in ("smoothing", "methods") and cls == camel


def test_method_config_defaults_are_the_class_defaults():
    cfg = OmegaConf.to_container(OmegaConf.load(CONF / "method" / "gyroflow_default.yaml"))
    cfg.pop("_target_")
    assert vars(GyroflowDefault(**cfg)) == vars(GyroflowDefault())
    assert build_method(OmegaConf.load(CONF / "method" / "plain3d.yaml")).smoother.time_constant == 0.25
    lp = OmegaConf.to_container(OmegaConf.load(CONF / "method" / "lowpass.yaml"))
    lp.pop("_target_")
    assert vars(LowPass(**lp)) == vars(LowPass())


def test_build_method_refuses_what_is_not_a_method():
    assert isinstance(build_method(OmegaConf.load(CONF / "method" / "vidstab.yaml")), ExternalMethod)
    assert isinstance(build_method({"_target_": "fwstab.smoothing.plain3d.Plain3D"}), Method)
    with pytest.raises(InputError, match="neither a Method nor an ExternalMethod"):
        build_method({"_target_": "fwstab.io.encoder.EncoderSettings"})  # neither a method nor a smoother
    from fwstab.stabilize.api import stabilize_source

    with pytest.raises(InputError, match="Plain3D is neither a Method"):  # refused before the input is read
        stabilize_source("/nonexistent.mp4", Plain3D(), "/nonexistent-out.mp4")


def test_an_imu_method_plans_the_smoothed_gyro_path(synthetic_clip):
    """The adapter's plan: the real path from the gyro at the frames' mid rows (one world frame with the
    per-row cameras), the smoother's output as the virtual camera, the intended path aligned on a synthetic
    clip."""
    d = synthetic_clip(ClipSpec("roll", 21, VideoConfig(width=160, height=90, fps=30.0, duration_s=1.0)))
    src = load_source(d, time_offset=0.0)
    rows = np.array([0.0, 44.5, 89.0])
    ctx = PlanContext(src, (2, src.n_frames - 1), rows)
    plan = SmootherMethod(Plain3D(0.25)).plan(ctx)
    real = ctx.real_path()
    n = src.n_frames - 3
    assert plan.q_virtual.shape == (n, 4) and plan.q_rows.shape == (n, 3, 4) and plan.t.shape == (n,)
    np.testing.assert_allclose(plan.q_virtual, Plain3D(0.25).smooth(real.t, real.q_mid), atol=0)
    np.testing.assert_allclose(plan.plot_real, real.q_mid, atol=0)
    # the mid-row sample (row 44.5 of 90) is the frame's mid-row camera
    np.testing.assert_allclose(np.abs(np.sum(plan.q_rows[:, 1] * real.q_mid, axis=1)), 1.0, atol=1e-9)
    assert plan.plot_intended is not None and plan.plot_intended.shape == (n, 4)


def test_a_model_without_a_usable_checkpoint_is_one_error_line(tmp_path):
    node = OmegaConf.load(CONF / "method" / "model.yaml")
    node.checkpoint = str(tmp_path / "missing.ckpt")
    with pytest.raises(InputError, match=r"missing\.ckpt: checkpoint not found"):
        build_method(node)

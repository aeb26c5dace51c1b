"""Every config composes and instantiates (Hydra compose API, in process); typos fail loudly."""

from __future__ import annotations

import importlib.resources
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_module
from hydra.errors import ConfigCompositionException
from hydra.utils import instantiate
from omegaconf import OmegaConf

from fwstab.apps.synthesize import clip_specs, synthesize
from fwstab.data import Dataset
from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel

CONF = importlib.resources.files("fwstab.conf")


def _group_options(group: str) -> list[str]:
    d = CONF / group
    return sorted(p.name[:-5] for p in d.iterdir() if p.name.endswith(".yaml"))


def _compose(overrides: list[str], name: str = "synthesize"):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        return compose(name, overrides=overrides)


@pytest.mark.parametrize("opt", _group_options("synth/camera"))
def test_cameras_instantiate(opt):
    cam = instantiate(_compose([f"synth/camera={opt}"]).synth.camera)
    assert isinstance(cam, CameraModel) and cam.width == 1920


@pytest.mark.parametrize("group", ["synth/video", "synth/scene", "synth/foreground", "synth/flight", "synth/imu"])
def test_every_option_composes_into_clip_specs(group):
    for opt in _group_options(group):
        overrides = [f"{group}={opt}"]
        if group == "synth/scene" and opt == "footage":
            overrides.append("synth.scene.path=x.mp4")
        cfg = _compose(overrides)
        specs = clip_specs(cfg)
        assert len(specs) == sum(cfg.splits.values())
        assert callable(instantiate(cfg.synth.scene))


def test_unknown_top_level_key_is_refused():
    with pytest.raises(ConfigCompositionException):
        _compose(["no_such_key=1"])


def test_unknown_nested_key_is_refused():
    cfg = _compose([])
    OmegaConf.set_struct(cfg, False)
    cfg.synth.flight.flap.freqency_hz = [1, 2]  # typo
    with pytest.raises(InputError, match="freqency_hz"):
        clip_specs(cfg)


def test_synthesize_in_process(tmp_path):
    cfg = _compose(
        [
            f"out={tmp_path / 'ds'}",
            "splits.train=2",
            "splits.val=1",
            "splits.test=1",
            "synth.video.duration_s=0.25",
            "synth.video.width=96",
            "synth.video.height=54",
        ]
    )
    root = synthesize(cfg)
    ds = Dataset.load(root)
    assert ds.ids("train") == ["train-000-architecture", "train-001-sky"]
    assert ds.ids("test") == ["test-000-architecture"]
    c = ds.clip("val-000-architecture")
    assert c.n_frames == 15 and c.has_gt
    info = yaml.safe_load((root / "dataset.yaml").read_text())
    assert info["seed"] == 0 and info["config"]["video"]["width"] == 96
    with pytest.raises(InputError, match="exists"):
        synthesize(cfg)


def test_cli_errors_are_one_line(tmp_path):
    (tmp_path / "ds").mkdir()
    (tmp_path / "ds" / "dataset.yaml").write_text("name: x\n")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "fwstab.synthesize",
            f"out={tmp_path / 'ds'}",
            "hydra.run.dir=" + str(tmp_path / "h"),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 2
    assert (
        r.stderr.strip().splitlines()[-1]
        == f"error: {tmp_path / 'ds'}: dataset exists (pass overwrite=true to regenerate it)"
    )
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "fwstab.synthesize",
            "categories=[forest]",
            "hydra.run.dir=" + str(tmp_path / "h"),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 2 and "unknown category 'forest'" in r.stderr
    assert not Path(tmp_path / "data").exists()


@pytest.mark.parametrize(
    ("app", "override", "expect"),
    [
        (["fwstab.synthesize"], "no_such_key=1", "Could not override 'no_such_key'"),
        (["fwstab", "synthesize"], "synth/video=huge", "Could not find 'synth/video/huge'"),
        (["fwstab", "import"], "orientaton=XYZ", "Could not override 'orientaton'"),
    ],
)
def test_config_typos_are_one_line_errors(tmp_path, app, override, expect):
    r = subprocess.run([sys.executable, "-m", *app, override], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: config: ") and expect in lines[0]
    assert not (tmp_path / "outputs").exists()


def test_prepare_shards_over_a_hydra_launcher(tmp_path):
    """`-m hydra/launcher=joblib num_shards=2 shard=0,1`: two jobs, each prepares half of the clips."""
    cfg = _compose(
        [f"out={tmp_path / 'ds'}", "splits.train=2", "splits.val=1", "splits.test=0", "synth.video.duration_s=0.25"]
    )
    root = synthesize(cfg)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "fwstab.prepare",
            "-m",
            "hydra/launcher=joblib",
            f"data={root}",
            "num_shards=2",
            "shard=0,1",
            "motion/flow=farneback",
            "motion.prepare.working_width=160",
            f"hydra.sweep.dir={tmp_path / 'sweep'}",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    (cache,) = (root / "cache").glob("prepare-*")
    assert sorted(p.name for p in cache.iterdir() if p.is_dir()) == [
        "train-000-architecture",
        "train-001-sky",
        "val-000-architecture",
    ]
    assert sorted(p.name for p in (tmp_path / "sweep").iterdir()) == ["0", "1", "multirun.yaml"]


def test_typed_options_check_scalar_types():
    """to_dataclass: an int field takes integral numbers only, a float field any number (as float), a bool
    field booleans; each mistake is one error naming the key."""
    from dataclasses import dataclass

    from fwstab.config import to_dataclass
    from fwstab.errors import InputError

    @dataclass
    class C:
        n: int = 1
        x: float = 0.5
        flag: bool = False
        maybe: int | None = None

    c = to_dataclass(C, {"n": 4.0, "x": 2, "flag": True, "maybe": None})
    assert (c.n, c.x, c.flag, c.maybe) == (4, 2.0, True, None) and type(c.n) is int and type(c.x) is float
    assert to_dataclass(C, {"maybe": 3}).maybe == 3
    for bad, msg in [
        ({"n": 18.5}, r"c.n must be an integer, got 18.5"),
        ({"n": "4"}, r"c.n must be an integer"),
        ({"x": "fast"}, r"c.x must be a number"),
        ({"flag": 1}, r"c.flag must be true or false"),
        ({"maybe": 0.5}, r"c.maybe must be an integer"),
    ]:
        with pytest.raises(InputError, match=msg):
            to_dataclass(C, bad, "c")


def _makefile_commands() -> list[list[str]]:
    """Every ``$(BIN)/fwstab ...`` command of the Makefile's recipes, split as the shell would (variables kept)."""
    import re
    import shlex

    from _shared import REPO

    text = (REPO / "Makefile").read_text().replace("\\\n", " ")
    for name, value in re.findall(r"^([A-Z_]+) :?= (.*)$", text, re.M):
        if name not in ("BIN", "VENV", "PYTHON", "STAMP"):
            text = text.replace(f"$({name})", value)
    cmds = []
    for line in text.splitlines():
        if "$(BIN)/fwstab " in line:
            part = line.split("$(BIN)/fwstab ", 1)[1]
            part = re.sub(r"\$\$\([^)]*\)", "x", part)  # a shell substitution ($$(git rev-parse ...))
            cmds.append(shlex.split(part.replace("$(REAL)", "../shared/data/real").split(" && ")[0]))
    return cmds


@pytest.mark.parametrize("args", _makefile_commands(), ids=lambda a: " ".join(a[:2]))
def test_the_makefiles_commands_compose(args):
    """`make run / train-full / report / report-real / report-footage` pass configs the apps accept."""
    from fwstab.apps.hydra_app import check_overrides
    from fwstab.cli import resolve

    name, module, rest = resolve(args)
    leaf = module.rsplit(".", 1)[-1]
    if module.startswith("fwstab.benchmark.") and leaf != "suite":
        leaf = f"benchmark_{leaf}"
    config = {"fwstab.benchmark.suite": "benchmark", "fwstab.apps.import_recording": "import"}.get(module, leaf)
    rest = [a.replace('"', "") if a.startswith("+provenance.") else a for a in rest]
    assert check_overrides(config, rest) is None, (name, rest)

"""Every command the README and the docs/ guides show works, so the guides cannot drift from the code.

Each fenced ``bash`` block of ``README.md`` and ``docs/*.md`` is split into commands (``\\`` continuations
joined, comments dropped, ``<placeholder>`` words replaced) and each command is checked by what it is:

- ``fwstab <command> [<sub-benchmark>] <overrides>``: resolved as the ``fwstab`` command resolves it
  (:func:`fwstab.cli.resolve`), then the app's config composed in-process with those overrides, Hydra's own
  (``hydra/launcher=...``, ``hydra.launcher.*``) included and a ``-m`` sweep's first values; a ``stabilize`` line
  also builds its method and options as the app does (a checkpoint placeholder stands for the shipped weights).
  Composing is what can be checked here for lines that need hardware or data this machine lacks (Slurm, a GoPro
  file, a trained run); the quickstart's video + log line also runs end to end (the slow test below);
- ``make <target>``: a target of the Makefile; ``pip install``: the pinned torch and the package's extras;
  ``source .venv/bin/activate``: the Makefile's venv; ``tensorboard --logdir``: the installed program.

Each fenced ``python`` block runs, in a folder holding a clip of the README's own ``fwstab synthesize`` data set
and tiny stand-ins for the file names the blocks use. Tables said to be copied from a generated report must be
that report's rows exactly. ``docs/research`` has its own command checks.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from _shared import REPO, lens_json

GUIDES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
SHIPPED = REPO / "src" / "fwstab" / "weights" / "full.ckpt"
PLACEHOLDER = "placeholder"
#: one test clip: the id ``fwstab synthesize`` gives the first clip of its test split
SPLIT_TEST_1 = ["splits.train=0", "splits.val=0", "splits.test=1"]


def fenced(path: Path, lang: str) -> list[tuple[int, str]]:
    """``(first line number, body)`` of each fenced block of ``lang`` in ``path``."""
    out, body, start, inside = [], [], 0, False
    for i, line in enumerate(path.read_text().splitlines(), 1):
        if not inside and line.strip() == f"```{lang}":
            inside, body, start = True, [], i + 1
        elif inside and line.strip() == "```":
            inside = False
            out.append((start, "\n".join(body)))
        elif inside:
            body.append(line)
    return out


def commands(body: str) -> list[tuple[int, list[str]]]:
    """``(line offset, argv)`` of each command of a bash block."""
    out, buf, first = [], "", 0
    for i, line in enumerate(body.splitlines()):
        if not buf:
            first = i
        if line.rstrip().endswith("\\"):
            buf += line.rstrip()[:-1] + " "
            continue
        text = re.sub(r"<[^<>\n]+>", PLACEHOLDER, buf + line)
        buf = ""
        argv: list[str] = []
        for tok in [*shlex.split(text, comments=True), "&&"]:
            if tok in ("&&", ";"):
                if argv:
                    out.append((first, argv))
                argv = []
            else:
                argv.append(tok)
    return out


def all_commands() -> list[tuple[str, list[str]]]:
    found = []
    for path in GUIDES:
        for start, body in fenced(path, "bash"):
            for off, argv in commands(body):
                found.append((f"{path.relative_to(REPO)}:{start + off}", argv))
    return found


COMMANDS = all_commands()


def test_the_blocks_are_found_and_the_splitter_discriminates():
    assert len(COMMANDS) > 40 and any(a[:2] == ["make", "test"] for _, a in COMMANDS)
    got = commands("fwstab a x=<clip dir> \\\n    'y=[1, 2]'   # c\nmake b && make c\n")
    assert got == [(0, ["fwstab", "a", f"x={PLACEHOLDER}", "y=[1, 2]"]), (2, ["make", "b"]), (2, ["make", "c"])]


# ------------------------------------------------------------------------------------------ fwstab lines
def config_name(module: str) -> str:
    """The Hydra config an app module's ``main`` composes (``main = hydra_app("<name>")(...)``)."""
    spec = importlib.util.find_spec(module)
    assert spec is not None and spec.origin, module
    found = re.findall(r'hydra_app\("(\w+)"', Path(spec.origin).read_text())
    assert len(found) == 1, f"{module}: no single hydra_app(...) main"
    return found[0]


def sweep_runs(args: list[str]) -> list[list[str]]:
    """The override lists a ``-m`` line's runs compose: every value of each sweep (``a=1,2``, ``range(4)``),
    the other sweeps at their first value (one list when nothing is swept)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(args)
    values = [
        [f"{o.get_key_element()}={v}" for v in o.sweep_string_iterator()] if o.is_sweep_override() else [o.input_line]
        for o in parsed
    ]
    firsts = [v[0] for v in values]
    runs = [firsts]
    for i, v in enumerate(values):
        runs += [[*firsts[:i], x, *firsts[i + 1 :]] for x in v[1:]]
    return runs


def compose_line(name: str, args: list[str]):
    """The app config (with its ``hydra`` node) of each run that ``args`` (a command's arguments after its
    name) give; Hydra's own flags (``-m``, ``--help``) are not overrides."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    overrides = [a for a in args if not a.startswith("-")]
    GlobalHydra.instance().clear()
    try:
        with initialize_config_module("fwstab.conf", version_base="1.3"):
            return [compose(name, overrides=run, return_hydra_config=True) for run in sweep_runs(overrides)]
    finally:
        GlobalHydra.instance().clear()


def check_stabilize(cfg) -> None:
    """Build the method and the options as ``fwstab stabilize`` does (a placeholder checkpoint is the shipped
    weights: composing cannot load a run that does not exist here)."""
    from omegaconf import OmegaConf

    from fwstab.methods import build_method
    from fwstab.stabilize.options import options_from_config

    OmegaConf.set_struct(cfg, False)
    if PLACEHOLDER in str(cfg.method.get("checkpoint") or ""):
        cfg.method.checkpoint = str(SHIPPED)
    del cfg["hydra"]
    build_method(cfg.method)
    options_from_config(cfg)


def check_fwstab(argv: list[str]) -> None:
    from fwstab import cli

    found = cli.resolve(argv[1:])
    assert found is not None, f"not a fwstab command: {argv[1] if len(argv) > 1 else '(none)'}"
    name, module, rest = found
    for cfg in compose_line(config_name(module), rest):
        if name == "stabilize":
            check_stabilize(cfg)


# ------------------------------------------------------------------------------------------ other programs
def makefile_targets() -> set[str]:
    return set(re.findall(r"^([A-Za-z0-9_.-]+):(?!=)", (REPO / "Makefile").read_text(), re.M))


def check_make(argv: list[str]) -> None:
    targets = makefile_targets()
    assert argv[1:], "make without a target"
    for t in argv[1:]:
        assert t in targets, f"make {t}: no such Makefile target (targets: {', '.join(sorted(targets))})"


def check_pip(argv: list[str]) -> None:
    tomllib = pytest.importorskip("tomllib")
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert argv[1] == "install", argv
    for arg in argv[2:]:
        if arg == "-e":
            continue
        if arg.startswith("torch=="):
            assert arg in project["dependencies"], f"{arg}: pyproject.toml pins {project['dependencies']}"
        elif arg.startswith("."):
            extras = re.fullmatch(r"\.(?:\[([\w,]+)\])?", arg)
            assert extras, arg
            for extra in filter(None, (extras.group(1) or "").split(",")):
                assert extra in project["optional-dependencies"], f"no extra {extra!r}"
        else:
            raise AssertionError(f"pip install {arg}: the guides install only torch and the package")


def check_source(argv: list[str]) -> None:
    venv = re.search(r"^VENV\s*\?=\s*(\S+)", (REPO / "Makefile").read_text(), re.M)
    assert venv and argv[1:] == [f"{venv.group(1)}/bin/activate"], argv


def check_tensorboard(argv: list[str]) -> None:
    assert argv[1:2] == ["--logdir"] and len(argv) == 3, argv
    scripts = {e.name for e in importlib.metadata.entry_points(group="console_scripts")}
    assert "tensorboard" in scripts, "tensorboard is not installed (a dependency in pyproject.toml)"


CHECKERS = {
    "fwstab": check_fwstab,
    "make": check_make,
    "pip": check_pip,
    "source": check_source,
    "tensorboard": check_tensorboard,
}


@pytest.mark.parametrize("where,argv", COMMANDS, ids=[f"{w} {' '.join(a[:2])}" for w, a in COMMANDS])
def test_every_command_of_the_guides_checks(where, argv):
    check = CHECKERS.get(argv[0])
    assert check is not None, f"{where}: no check for {argv[0]!r} commands (add one to {Path(__file__).name})"
    check(argv)


def test_the_checks_refuse_what_is_wrong():
    for argv in (
        ["fwstab", "stabilise", "input=a"],
        ["fwstab", "stabilize", "input=a", "metod=plain3d"],
        ["fwstab", "stabilize", "input=a", "method=plain4d"],
        ["fwstab", "stabilize", "input=a", "method.time_constnt=1"],
        ["fwstab", "stabilize", "input=a", "hydra/launcher=slurmm"],
        ["fwstab", "stabilize", "input=a", "hydra/launcher=joblib", "hydra.launcher.n_job=2"],
        ["fwstab", "train", "-m", "+ablation=fc_head,fc_heads"],
        ["fwstab", "benchmark", "thruput", "repeats=3"],
        ["make", "reports"],
        ["pip", "install", "torch==2.0.0"],
        ["tensorboard", "--log", "x"],
    ):
        with pytest.raises(Exception):  # noqa: B017 - an assertion or the config error itself
            CHECKERS[argv[0]](argv)
    check_fwstab(["fwstab", "train", "-m", "+ablation=fc_head,concat_fusion"])  # a sweep: every value composes
    runs = [["a=1", "b=x", "c=0"], ["a=2", "b=x", "c=0"], ["a=1", "b=x", "c=1"]]
    assert sweep_runs(["a=1,2", "b=x", "c=range(2)"]) == runs


def test_make_targets_named_in_the_text_exist():
    targets = makefile_targets()
    for path in GUIDES:
        for t in re.findall(r"`make ([A-Za-z0-9_-]+)`", path.read_text()):
            assert t in targets, f"{path.relative_to(REPO)}: `make {t}` is not a Makefile target"


def test_the_readme_shows_the_two_commands_first():
    first = fenced(REPO / "README.md", "bash")[0][1]
    assert [a[:2] for _, a in commands(first)] == [["make", "test"], ["make", "run"]]


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_links_between_the_guides_resolve():
    assert slug("Scores (`fwstab evaluate`)") == "scores-fwstab-evaluate"
    for path in GUIDES:
        for target, anchor in re.findall(r"\]\(([^)#\s]*)(?:#([^)\s]*))?\)", path.read_text()):
            if target.startswith(("http://", "https://")):
                continue
            dest = (path.parent / target).resolve() if target else path
            assert dest.exists(), f"{path.relative_to(REPO)}: link to {target}, which does not exist"
            if anchor:
                heads = {slug(h) for h in re.findall(r"^#+ (.+)$", dest.read_text(), re.M)}
                assert anchor in heads, f"{path.relative_to(REPO)}: no heading #{anchor} in {target or path.name}"


# ------------------------------------------------------------------------------------------ copied tables
def test_copied_tables_are_the_reports_rows():
    n = 0
    for path in GUIDES:
        lines = path.read_text().splitlines()
        for i, line in enumerate(lines):
            m = re.search(r"copied from `(reports/[\w-]+/README\.md)`", line)
            if not m:
                continue
            report = set((REPO / m.group(1)).read_text().splitlines())
            j = next(k for k in range(i, len(lines)) if lines[k].startswith("|"))
            while j < len(lines) and lines[j].startswith("|"):
                assert lines[j] in report, f"{path.relative_to(REPO)}:{j + 1} is not a row of {m.group(1)}"
                j, n = j + 1, n + 1
    assert n > 20


def test_no_history_in_the_guides():
    bad = re.compile(r"session [0-9]|issue [0-9]+|#1[0-9]\b", re.I)
    for path in [*GUIDES, *sorted((REPO / "docs").rglob("*.md"))]:
        for i, line in enumerate(path.read_text().splitlines(), 1):
            assert not bad.search(line), f"{path.relative_to(REPO)}:{i}: {line.strip()}"


# ------------------------------------------------------------------------------------------ python blocks


def make_workspace(root: Path, duration_s: float) -> Path:
    """A folder with one clip of the README's ``fwstab synthesize`` data set (its first test clip, shorter) and
    the file names the guides use: a video with a ``.gcsv``, a deg/s csv and lens profiles."""
    from hydra import compose, initialize_config_module

    from fwstab.apps.synthesize import synthesize
    from fwstab.data.clip import read_imu_csv
    from fwstab.io.gcsv import write_gcsv

    data = root / "data" / "synth-small"
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose("synthesize", overrides=[f"out={data}", *SPLIT_TEST_1, f"synth.video.duration_s={duration_s}"])
        synthesize(cfg)
    clip = data / "clips" / "test-000-architecture"
    for name in ("flight.mp4", "v.mp4"):
        shutil.copy2(clip / "video.mp4", root / name)
    imu = read_imu_csv(clip / "imu.csv")
    write_gcsv(root / "flight.gcsv", imu, "XYZ", gscale=1e-4, ascale=1e-3)
    table = np.loadtxt(clip / "imu.csv", delimiter=",", skiprows=1)
    table[:, 1:4] = np.degrees(table[:, 1:4])
    np.savetxt(root / "gyro.csv", table, delimiter=",", header="t,gx,gy,gz,ax,ay,az", comments="")
    for name in ("walksnail.json", "lens.json"):
        (root / name).write_text(json.dumps(lens_json(clip)))
    return root


def test_the_python_api_reads_a_clip_the_readmes_synthesize_makes():
    from hydra import compose, initialize_config_module

    from fwstab.synth.generate import plan_dataset

    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose("synthesize")
    made = {f"{cfg.out}/clips/{e.id}" for e, _ in plan_dataset(dict(cfg.splits), list(cfg.categories), cfg.seed)}
    assert ["fwstab", "synthesize"] in [a for _, a in COMMANDS]
    blocks = [body for _, body in fenced(REPO / "README.md", "python")]
    named = [c for body in blocks for c in re.findall(r'"(data/\S+/clips/\S+?)"', body)]
    assert named and set(named) <= made, f"the README's Python API reads {named}; `fwstab synthesize` makes {made}"


PYTHON_BLOCKS = [(f"{p.relative_to(REPO)}:{s}", b) for p in GUIDES for s, b in fenced(p, "python")]


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    return make_workspace(tmp_path_factory.mktemp("guides"), duration_s=1.0)


@pytest.mark.parametrize("where,body", PYTHON_BLOCKS, ids=[w for w, _ in PYTHON_BLOCKS])
def test_every_python_example_runs(where, body, workspace, tmp_path, monkeypatch):
    run_dir = Path(shutil.copytree(workspace, tmp_path / "ws"))
    monkeypatch.chdir(run_dir)
    exec(compile(body, where, "exec"), {"__name__": "__guide__"})


# ------------------------------------------------------------------------------------------ end to end
def quickstart_line(needle: str) -> list[str]:
    block = next(b for _, b in fenced(REPO / "README.md", "bash") if "fwstab stabilize" in b)
    return next(a for _, a in commands(block) if needle in a)


@pytest.mark.slow
def test_the_quickstart_stabilizes_a_video_with_its_log(tmp_path):
    """The quickstart's video + ``.gcsv`` + lens line, as the README prints it, on a synthetic flight."""
    from fwstab.io.video import probe_video

    ws = make_workspace(tmp_path, duration_s=2.0)
    argv = quickstart_line("imu=flight.gcsv")
    r = subprocess.run([sys.executable, "-m", *argv], cwd=ws, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    out = ws / "flight-stab.mp4"
    assert probe_video(out).n_frames == probe_video(ws / "flight.mp4").n_frames == 120
    assert (ws / "flight-stab.path.png").stat().st_size > 0
    path = np.load(ws / "flight-stab.path.npz")
    assert path["q_virtual"].shape == (120, 4)
    assert "sync: IMU offset" in r.stdout + r.stderr


@pytest.mark.slow
def test_the_quickstart_stabilizes_a_camera_file(tmp_path):
    """The quickstart's first line, as the README prints it, on the shared GoPro recording: the IMU, its axes and
    the lens (lens=auto) come from the file itself."""
    from _shared import shared_dir
    from fwstab.io.video import probe_video

    shutil.copy2(shared_dir("data", "real", "gopro-karma", "karma.mp4"), tmp_path / "GX010001.MP4")
    argv = quickstart_line("input=GX010001.MP4")
    r = subprocess.run([sys.executable, "-m", *argv], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "lens=auto: GoPro HERO5 Black" in r.stdout + r.stderr
    assert probe_video(tmp_path / "GX010001-stab.mp4").n_frames == probe_video(tmp_path / "GX010001.MP4").n_frames

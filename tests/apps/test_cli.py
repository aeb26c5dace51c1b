"""The ``fwstab`` command: every command and sub-benchmark resolves to its app, ``--help`` works with
overrides before it, an unknown command is one error line."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

from fwstab import cli


def _run(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fwstab", *args], capture_output=True, text=True, cwd=cwd)


def test_resolve_names_the_app_and_passes_the_rest_unchanged():
    assert cli.resolve(["stabilize", "input=a.mp4", "-m"]) == (
        "stabilize",
        "fwstab.apps.stabilize",
        ["input=a.mp4", "-m"],
    )
    assert cli.resolve(["benchmark", "throughput", "process=true"]) == (
        "benchmark throughput",
        "fwstab.benchmark.throughput",
        ["process=true"],
    )
    assert cli.resolve(["benchmark", "data=x"])[1] == "fwstab.benchmark.suite"  # an override, not a sub-benchmark
    assert cli.resolve(["stabilise"]) is None and cli.resolve([]) is None


@pytest.mark.parametrize("module", sorted({m for m, _ in [*cli.COMMANDS.values(), *cli.BENCHMARKS.values()]}))
def test_every_app_module_has_a_main(module):
    assert callable(importlib.import_module(module).main)


# one override before --help (argparse refuses a positional after an option unless the app puts its own first)
HELP_CASES = [
    ("stabilize", "method=plain3d"),
    ("import", "import_format=gcsv"),
    ("train", "+ablation=fc_head"),
    ("benchmark", "throughput", "repeats=1"),
]


@pytest.mark.parametrize("args", HELP_CASES, ids=lambda a: " ".join(a))
def test_help_with_overrides_prints_the_app_and_its_config(args, tmp_path):
    r = _run(*args, "--help", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "== Config ==" in r.stdout and f"fwstab {' '.join(a for a in args if '=' not in a)}" in r.stdout
    assert not (tmp_path / "outputs").exists()


def test_the_command_list_and_an_unknown_command():
    r = _run("--help")
    assert r.returncode == 0 and all(name in r.stdout for name in cli.COMMANDS)
    r = _run("stabilise", "input=a.mp4")
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        "error: unknown command 'stabilise'; one of: " + ", ".join(cli.COMMANDS) + " (fwstab --help)"
    ]

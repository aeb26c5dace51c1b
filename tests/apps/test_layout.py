"""The package's shape: the layer contracts hold (import-linter, also in `make lint`), every package is in
them, no private name is imported across packages, no module passes the size limit."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

from _shared import REPO

SRC = REPO / "src" / "fwstab"
MAX_LINES = 460


def _modules() -> list[Path]:
    return sorted(p for p in SRC.rglob("*.py") if "conf" not in p.relative_to(SRC).parts)


def private_imports(source: str, package: str) -> list[str]:
    """``from fwstab.x.y import _name`` lines of a module of ``package`` (a top-level package or module) where
    ``fwstab.x.y`` lies outside it (the modules of one package may share private names)."""
    bad = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "fwstab":
            inside = node.module == package or node.module.startswith(package + ".")
            bad += [f"from {node.module} import {a.name}" for a in node.names if a.name.startswith("_") and not inside]
    return bad


def test_no_private_name_is_imported_across_packages():
    bad = []
    for path in _modules():
        rel = path.relative_to(SRC).with_suffix("").parts
        package = "fwstab." + rel[0]  # the top-level package, or a top-level module (an app)
        bad += [f"{path.relative_to(SRC)}: {b}" for b in private_imports(path.read_text(), package)]
    assert not bad, "\n".join(bad)


def test_the_private_import_check_discriminates():
    src = "from fwstab.motion.prepare import _hidden, shown\nfrom fwstab.warp import _kernel\n"
    assert private_imports(src, "fwstab.stabilize") == [
        "from fwstab.motion.prepare import _hidden",
        "from fwstab.warp import _kernel",
    ]
    assert private_imports(src, "fwstab.warp") == ["from fwstab.motion.prepare import _hidden"]
    assert private_imports(src, "fwstab.motion") == ["from fwstab.warp import _kernel"]
    assert private_imports(src, "fwstab") == []  # the check's granularity: a top-level package or module


TESTS = SRC.parents[1] / "tests"


@pytest.mark.parametrize(
    "path", _modules() + sorted(TESTS.rglob("*.py")), ids=lambda p: str(p.relative_to(SRC.parents[1]))
)
def test_modules_stay_small(path):
    n = len(path.read_text().splitlines())
    assert n <= MAX_LINES, f"{path.relative_to(SRC.parents[1])} has {n} lines (limit {MAX_LINES}): split it"


def test_every_package_is_in_the_layer_contract():
    tomllib = pytest.importorskip("tomllib")
    cfg = tomllib.loads((SRC.parents[1] / "pyproject.toml").read_text())["tool"]["importlinter"]
    layers = next(c for c in cfg["contracts"] if c["type"] == "layers")["layers"]
    named = {m.strip() for line in layers for m in line.replace("|", ":").split(":")}
    modules = [p.stem for p in SRC.glob("*.py") if p.stem != "__init__"]
    packages = [p.parent.name for p in SRC.glob("*/__init__.py") if p.parent.name != "conf"]
    top = {f"fwstab.{m}" for m in modules + packages}
    assert top - named == set(), f"packages/modules missing from the layers contract: {sorted(top - named)}"


def _lint_imports(cwd: Path, pythonpath: Path | None = None) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("lint-imports")
    if not exe.exists():
        pytest.skip(f"import-linter is not installed beside {sys.executable} (pip install -e '.[dev]')")
    env = dict(os.environ, **({"PYTHONPATH": str(pythonpath)} if pythonpath else {}))
    return subprocess.run([str(exe), "--no-cache"], cwd=cwd, capture_output=True, text=True, env=env)


def test_the_layer_contracts_hold():
    r = _lint_imports(SRC.parents[1])
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "2 kept, 0 broken" in r.stdout


def test_a_wrong_way_import_breaks_the_layers(tmp_path):
    """The same kind of contract on a two-layer package with an upward import fails."""
    pkg = tmp_path / "src" / "toy"
    for sub in ("low", "high"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "high" / "a.py").write_text("from toy.low import b\n")
    (pkg / "low" / "b.py").write_text("def f():\n    from toy.high import a  # the wrong way, even inside a function\n")
    (tmp_path / "pyproject.toml").write_text(
        '[tool.importlinter]\nroot_package = "toy"\n[[tool.importlinter.contracts]]\nname = "l"\ntype = "layers"\n'
        'layers = ["toy.high", "toy.low"]\n'
    )
    r = _lint_imports(tmp_path, tmp_path / "src")
    assert r.returncode != 0 and "toy.low is not allowed to import toy.high" in r.stdout


#: where printing is the job: the command line (apps, benchmarks, the dispatcher), the error contract, the console
PRINTERS = ("apps/", "benchmark/", "cli.py", "errors.py", "utils/console.py")


def test_library_code_logs_instead_of_printing():
    bad = []
    for path in _modules():
        rel = str(path.relative_to(SRC))
        if rel.startswith(PRINTERS):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print":
                bad.append(f"{rel}:{node.lineno}")
    assert not bad, "print() in library code (use logging.getLogger(__name__)): " + ", ".join(bad)


def test_library_messages_reach_a_caller_through_logging(caplog):
    """A Python caller captures (or silences) what the library says; the apps' console prints it."""
    import logging

    from fwstab.utils.console import console_logging

    log = logging.getLogger("fwstab.some.module")
    with caplog.at_level(logging.INFO, logger="fwstab"):
        log.warning("a library warning")
    assert [r.getMessage() for r in caplog.records] == ["a library warning"]
    with console_logging():
        assert logging.getLogger("fwstab").propagate is False
    assert logging.getLogger("fwstab").propagate is True  # restored

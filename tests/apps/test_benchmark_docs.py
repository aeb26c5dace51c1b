"""Every ``fwstab benchmark <name>`` command the research notes (``docs/research``) cite composes its config as
written: the sub-benchmark exists and each override names one of its options (``[opt=value]`` marks an optional
one; ``$d`` is a data set of the surrounding loop)."""

from __future__ import annotations

import re
import shlex

import pytest
from hydra import compose, initialize_config_module

from _shared import REPO
from fwstab import cli

#: the sub-benchmarks whose config is not ``benchmark_<name>``
CONFIGS = {"suite": "benchmark", "exact-stability": "benchmark_exact_stability", "live-gaps": "benchmark_live_gaps"}


def _commands() -> list[tuple[str, str, list[str]]]:
    out = []
    for md in sorted((REPO / "docs" / "research").glob("*.md")):
        for block in re.findall(r"```bash\n(.*?)```", md.read_text(), re.S):
            for line in block.replace("\\\n", " ").splitlines():
                for part in re.split(r";\s*|\bdo\b|\bdone\b", line):
                    m = re.search(r"fwstab benchmark (\S+)(.*)", part)
                    if not m or m.group(1) not in cli.BENCHMARKS or m.group(1) in ("suite", "throughput", "training"):
                        continue
                    rest = re.sub(r"\s#.*$", "", m.group(2)).replace("$d", "data/synth-bench")
                    rest = re.sub(r"\[([a-z0-9_.]+=[^\]\s]*)\]", r"\1", rest)
                    out.append((md.name, m.group(1), shlex.split(rest)))
    return out


COMMANDS = _commands()


def test_the_notes_cite_the_path_level_commands():
    assert {sub for _, sub, _ in COMMANDS} >= {"paths", "oracle", "bands", "floor", "sync", "phases", "objective"}


@pytest.mark.parametrize(("note", "sub", "args"), COMMANDS, ids=[f"{n}:{s}" for n, s, _ in COMMANDS])
def test_a_cited_command_composes(note, sub, args):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        compose(CONFIGS.get(sub, "benchmark_" + sub.replace("-", "_")), overrides=args)

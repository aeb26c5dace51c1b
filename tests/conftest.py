"""Shared fixtures: synthetic clips generated once per test session (per xdist worker) and reused by every
module that asks for the same spec (the read-only ``../shared`` data is found by ``_shared.shared_dir``).

``synthetic_clip(spec, camera=WALKSNAIL_AVATAR_PRO, scene=procedural_scene)`` returns the clip folder of a
:class:`~fwstab.synth.generate.ClipSpec`; the folder is shared, so a test that changes it must copy it first
(``copy_clip``). Specs are compared by value: two modules asking for the same clip get the same folder.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO
from fwstab.synth.generate import ClipSpec, generate_clip
from fwstab.synth.scene import procedural_scene


@pytest.fixture(scope="session")
def synthetic_clip(tmp_path_factory) -> Callable[..., Path]:
    root = tmp_path_factory.mktemp("clips")
    made: dict[tuple, Path] = {}

    def make(spec: ClipSpec, camera=WALKSNAIL_AVATAR_PRO, scene=procedural_scene) -> Path:
        key = (repr(spec), repr(camera), getattr(scene, "__qualname__", repr(scene)))
        if key not in made:
            made[key] = generate_clip(root / f"clip-{len(made):03d}", spec, camera, scene)
        return made[key]

    return make


@pytest.fixture
def copy_clip(tmp_path) -> Callable[[Path], Path]:
    """A private copy of a (shared) clip folder, for tests that modify it."""

    def copy(src: Path, name: str | None = None) -> Path:
        return Path(shutil.copytree(src, tmp_path / (name or src.name)))

    return copy

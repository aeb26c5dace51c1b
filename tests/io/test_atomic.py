"""Atomic outputs (fwstab.io.atomic): a folder or file appears whole or not at all, an old output survives a
failed replacement, permissions are the umask's."""

from __future__ import annotations

import os
import stat

import pytest

from fwstab.errors import InputError
from fwstab.io.atomic import atomic_dir, atomic_file, write_text_atomic


def test_atomic_dir_success_failure_and_permissions(tmp_path):
    target = tmp_path / "a" / "out"
    with pytest.raises(ValueError), atomic_dir(target) as tmp:
        (tmp / "x.txt").write_text("partial")
        raise ValueError("interrupted")
    assert not target.exists() and os.listdir(tmp_path / "a") == []
    with atomic_dir(target) as tmp:
        assert tmp.parent == target.parent and tmp.name.startswith(".out.tmp-")
        (tmp / "x.txt").write_text("done")
        assert not target.exists()
    assert (target / "x.txt").read_text() == "done"
    assert os.listdir(tmp_path / "a") == ["out"]
    ref = tmp_path / "plain"
    ref.mkdir()
    assert stat.S_IMODE(target.stat().st_mode) == stat.S_IMODE(ref.stat().st_mode)
    # overwrite: the old folder is replaced only once the new one is complete
    with pytest.raises(InputError, match="output folder exists"), atomic_dir(target):
        pass
    with pytest.raises(ValueError), atomic_dir(target, overwrite=True) as tmp:
        (tmp / "y.txt").write_text("new")
        raise ValueError
    assert (target / "x.txt").read_text() == "done" and not (target / "y.txt").exists()
    with atomic_dir(target, overwrite=True) as tmp:
        (tmp / "y.txt").write_text("new")
    assert sorted(os.listdir(target)) == ["y.txt"] and os.listdir(tmp_path / "a") == ["out"]


def test_atomic_dir_restores_old_output_when_final_rename_fails(tmp_path, monkeypatch):
    target = tmp_path / "out"
    with atomic_dir(target) as tmp:
        (tmp / "v1").write_text("1")
    real_replace = os.replace

    def replace(src, dst):
        if ".tmp-" in str(src):
            raise OSError("rename failed")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OSError, match="rename failed"), atomic_dir(target, overwrite=True) as tmp:
        (tmp / "v2").write_text("2")
    monkeypatch.undo()
    assert os.listdir(target) == ["v1"] and os.listdir(tmp_path) == ["out"]


def test_atomic_dir_overwrites_a_file(tmp_path):
    target = tmp_path / "out"
    target.write_text("a file")
    with atomic_dir(target, overwrite=True) as tmp:
        (tmp / "x").write_text("1")
    assert target.is_dir() and os.listdir(tmp_path) == ["out"]


def test_atomic_file(tmp_path):
    target = tmp_path / "sub" / "data.yaml"
    with pytest.raises(KeyError), atomic_file(target) as tmp:
        assert tmp.suffix == ".yaml" and tmp.parent == target.parent
        tmp.write_text("partial")
        raise KeyError
    assert os.listdir(tmp_path / "sub") == []
    write_text_atomic(target, "a: 1\n")
    assert target.read_text() == "a: 1\n" and os.listdir(tmp_path / "sub") == ["data.yaml"]
    ref = tmp_path / "ref.txt"
    ref.write_text("x")
    assert stat.S_IMODE(target.stat().st_mode) == stat.S_IMODE(ref.stat().st_mode)
    with pytest.raises(InputError, match="output exists"), atomic_file(target, overwrite=False):
        pass
    write_text_atomic(target, "a: 2\n")
    assert target.read_text() == "a: 2\n"

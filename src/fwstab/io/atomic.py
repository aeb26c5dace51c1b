"""Atomic outputs: write under a temporary name beside the target, move into place on success.

An interrupted run leaves at most a ``.<name>.tmp-*`` entry (removed on any exception), never a
half-written file or folder at the target path.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path

from fwstab.errors import InputError


def tmp_sibling(path: Path, is_dir: bool) -> Path:
    """Create (exclusively) and return an empty temporary file or folder beside ``path``.

    Created with the ordinary permissions (``0o666`` / ``0o777`` less the umask), not ``tempfile``'s
    owner-only ``0o600`` / ``0o700``: the temporary becomes the output, which should be as readable as any
    file the user writes.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(100):
        token = secrets.token_hex(4)
        if is_dir:
            tmp = path.parent / f".{path.name}.tmp-{token}"
            try:
                os.mkdir(tmp)
            except FileExistsError:
                continue
        else:
            tmp = path.parent / f".{path.stem}.tmp-{token}{path.suffix}"
            try:
                fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            except FileExistsError:
                continue
            os.close(fd)
        return tmp
    raise FileExistsError(f"{path}: no free temporary name beside it")


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike[str], overwrite: bool = True) -> Iterator[Path]:
    """Yield a temporary path (same folder and suffix as ``path``); rename it to ``path`` on success."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise InputError(path, "output exists (pass overwrite=true to replace it)")
    tmp = tmp_sibling(path, is_dir=False)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str], overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; on success it replaces ``path`` (an existing folder is
    refused unless ``overwrite``, then removed only after the new one is complete)."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise InputError(path, "output folder exists (pass overwrite=true to replace it)")
    tmp = tmp_sibling(path, is_dir=True)
    try:
        yield tmp
        old = None
        if path.exists():
            old = path.with_name(f".{path.name}.old-{os.getpid()}")
            os.replace(path, old)
        try:
            os.replace(tmp, path)
        except BaseException:
            if old is not None:  # put the previous output back rather than leave nothing
                os.replace(old, path)
            raise
        if old is not None:
            if old.is_dir() and not old.is_symlink():
                shutil.rmtree(old, ignore_errors=True)
            else:
                old.unlink()
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    with atomic_file(path) as tmp:
        tmp.write_text(text)

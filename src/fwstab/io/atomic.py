"""Atomic outputs: write under a temporary name beside the target, move into place on success.

An interrupted run leaves at most a ``.<name>.tmp-<pid>-*`` entry (removed on any exception), never a
half-written file or folder at the target path. A run killed outright (``kill -9``, power loss) cannot remove
its temporary; the next run writing the same target does (:func:`remove_stale`): temporaries named with the
process id of a process that no longer runs on this machine. A signal that lands between two statements (after a
temporary is created, before the code that removes it holds it) is covered too: every temporary this process
creates is listed until it is moved into place or removed, and an app stopped by a signal or Ctrl-C removes
what is still listed (:func:`fwstab.errors.on_stop`).
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
from collections.abc import Callable, Iterator
from concurrent.futures import Future, wait
from pathlib import Path

from fwstab.errors import InputError, on_stop

_LIVE: set[Path] = set()  # temporaries this process created and has not moved into place or removed


def release(tmp: Path) -> None:
    """``tmp`` (from :func:`tmp_sibling`) was moved into place or removed: stop listing it."""
    _LIVE.discard(tmp)


def _remove_live() -> None:
    for p in list(_LIVE):
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
        _LIVE.discard(p)


on_stop(_remove_live)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def _stale_pattern(path: Path, is_dir: bool) -> re.Pattern[str]:
    name = re.escape(path.name if is_dir else path.stem)
    suffix = "" if is_dir else re.escape(path.suffix)
    return re.compile(rf"\.{name}\.(?:tmp|old)-(\d+)(?:-[0-9a-f]+)?{suffix}")


def remove_stale(path: Path, is_dir: bool) -> list[Path]:
    """Remove the temporaries of ``path`` left by killed runs (``.<name>.tmp-<pid>-<token>``, and
    ``.<name>.old-<pid>`` of a folder swap) whose process no longer runs; returns what was removed."""
    if not path.parent.is_dir():
        return []
    pat, gone = _stale_pattern(path, is_dir), []
    for p in path.parent.iterdir():
        m = pat.fullmatch(p.name)
        if m is None or int(m.group(1)) == os.getpid() or _pid_alive(int(m.group(1))):
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
        gone.append(p)
    return gone


def tmp_sibling(path: Path, is_dir: bool) -> Path:
    """Create (exclusively) and return an empty temporary file or folder beside ``path``.

    Created with the ordinary permissions (``0o666`` / ``0o777`` less the umask), not ``tempfile``'s
    owner-only ``0o600`` / ``0o700``: the temporary becomes the output, which should be as readable as any
    file the user writes.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(path, is_dir)
    for _ in range(100):
        token = f"{os.getpid()}-{secrets.token_hex(3)}"
        name = f".{path.name}.tmp-{token}" if is_dir else f".{path.stem}.tmp-{token}{path.suffix}"
        tmp = path.parent / name
        _LIVE.add(tmp)
        try:
            if is_dir:
                os.mkdir(tmp)
            else:
                os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:
            _LIVE.discard(tmp)
            continue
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
        tmp.unlink(missing_ok=True)
        release(tmp)


def only_names(names: set[str] | frozenset[str], required: str | None = None) -> Callable[[Path], bool]:
    """A ``replaceable`` test for :func:`atomic_dir`: the existing folder holds nothing but entries named in
    ``names`` (and ``required``, when given, is one of them): it is an earlier output of the same writer."""

    def ok(folder: Path) -> bool:
        have = {p.name for p in folder.iterdir()}
        return have <= set(names) and (required is None or required in have)

    return ok


def _empty(folder: Path) -> bool:
    return not any(folder.iterdir())


@contextlib.contextmanager
def atomic_dir(
    path: str | os.PathLike[str], overwrite: bool = False, replaceable: Callable[[Path], bool] = _empty
) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; on success it replaces ``path`` (an existing folder is
    refused unless ``overwrite``, then removed only after the new one is complete).

    ``overwrite`` never removes a folder that holds the user's data: an existing ``path`` is replaced only
    when ``replaceable(path)`` says it is an earlier output of the same writer (by default only an empty
    folder; see :func:`only_names`); a file or link at ``path`` is never replaced."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise InputError(path, "output folder exists (pass overwrite=true to replace it)")
    if path.exists() or path.is_symlink():
        if path.is_symlink() or not path.is_dir():
            raise InputError(path, "output exists and is not a folder: refusing to replace it")
        if not replaceable(path):
            raise InputError(
                path,
                "the folder holds files this step did not write: refusing to replace it "
                "(choose a new output folder, or remove it yourself)",
            )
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
            shutil.rmtree(old, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
        release(tmp)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    with atomic_file(path) as tmp:
        tmp.write_text(text)


class OutputSet:
    """The files one run writes, claimed at the start and committed together at the end.

    ``with OutputSet([out, sbs, png, npz]) as outs:`` claims the set with an exclusive lock file beside the first
    output (``.<name>.lock``, holding the process id; a lock whose process no longer runs is taken over), so a
    second run writing the same outputs is refused while this one runs; :meth:`stage` gives each output a
    temporary beside it, :meth:`scratch` a folder for the run's own temporaries (removed at the end, and by the
    next run writing the same output if this process was killed), :meth:`writer` a thread writing a staged file
    (waited for before the temporaries go); :meth:`commit` moves every staged file into place. Leaving the block
    without a commit (an error, a signal) removes the temporaries: nothing appears at any target, and a target
    that existed is left as it was."""

    def __init__(self, targets: list[str | os.PathLike[str] | None]) -> None:
        self.targets = [Path(t) for t in targets if t is not None]
        if not self.targets:
            raise ValueError("OutputSet needs at least one output")
        self.lock = self.targets[0].with_name(f".{self.targets[0].name}.lock")
        self._staged: dict[Path, Path] = {}
        self._writers: list[Future] = []
        self._scratch: Path | None = None
        self._locked = False

    def __enter__(self) -> OutputSet:
        self.lock.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(2):
            try:
                fd = os.open(self.lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            except FileExistsError:
                try:
                    pid = int(self.lock.read_text().strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                if pid and pid != os.getpid() and _pid_alive(pid):
                    raise InputError(
                        self.targets[0], f"another fwstab run (process {pid}) is writing this output now"
                    ) from None
                self.lock.unlink(missing_ok=True)  # a killed run's lock
                continue
            with os.fdopen(fd, "w") as f:
                f.write(str(os.getpid()))
            self._locked = True
            return self
        raise InputError(self.targets[0], "cannot claim the output (its lock file keeps reappearing)")

    def stage(self, target: str | os.PathLike[str]) -> Path:
        """The temporary that becomes ``target`` at :meth:`commit` (created empty, exclusively)."""
        target = Path(target)
        if target not in self._staged:
            self._staged[target] = tmp_sibling(target, is_dir=False)
        return self._staged[target]

    def writer(self, job: Future) -> Future:
        """``job``, a thread writing a staged file (the path plot beside the transcode): leaving the block waits
        for it before the temporaries are removed, so that none reappears after them."""
        self._writers.append(job)
        return job

    def scratch(self) -> Path:
        """A folder for the run's temporaries, beside the first output (one per run)."""
        if self._scratch is None:
            self._scratch = tmp_sibling(self._work_name(), is_dir=True)
        return self._scratch

    def _work_name(self) -> Path:
        return self.targets[0].with_name(f"{self.targets[0].name}.work")

    def commit(self) -> None:
        """Move every staged file that was written into place (an empty stage file is dropped)."""
        for target, tmp in list(self._staged.items()):
            if tmp.exists() and tmp.stat().st_size > 0:
                os.replace(tmp, target)
            else:
                tmp.unlink(missing_ok=True)
            release(tmp)
            del self._staged[target]

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._writers:
            wait(self._writers)
        for tmp in self._staged.values():
            tmp.unlink(missing_ok=True)
            release(tmp)
        self._staged.clear()
        if self._scratch is not None:
            shutil.rmtree(self._scratch, ignore_errors=True)
            release(self._scratch)
        remove_stale(self._work_name(), is_dir=True)
        if self._locked:
            self.lock.unlink(missing_ok=True)
            self._locked = False

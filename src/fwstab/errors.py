"""User-facing errors: one line that names the file and the problem.

Every stage raises :class:`InputError` for bad input it can name (a file, a frame, a config key). The Hydra
entry points wrap their body in :func:`cli_errors`, which prints ``error: <file>: <problem>`` on one line to
stderr and exits with status 2, instead of a traceback; so does an ``OSError`` that names a file (a folder
that cannot be written, a full disk).
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from os import PathLike


class FwstabError(Exception):
    """Base class of the errors fwstab reports to users."""


class InputError(FwstabError):
    """Bad user input: ``str(err)`` is ``"<path>: <problem>"`` (or just the problem without a path)."""

    def __init__(self, path: str | PathLike[str] | None, problem: str) -> None:
        self.path = None if path is None else str(path)
        self.problem = " ".join(str(problem).split())  # keep it on one line
        super().__init__(self.problem if self.path is None else f"{self.path}: {self.problem}")


@contextlib.contextmanager
def cli_errors() -> Iterator[None]:
    """Turn :class:`FwstabError` into a one-line message on stderr and exit status 2."""
    try:
        yield
    except FwstabError as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    except OSError as err:  # a path the user gave that cannot be read or written (permissions, disk full, ...)
        if err.filename is None:
            raise
        print(f"error: {err.filename}: {err.strerror or err}", file=sys.stderr)
        raise SystemExit(2) from None

"""User-facing errors: one line that names the file and the problem.

Every stage raises :class:`InputError` for bad input it can name (a file, a frame, a config key). The Hydra
entry points wrap their body in :func:`cli_errors`, which prints ``error: <file>: <problem>`` on one line to
stderr and exits with status 2, instead of a traceback; so does an ``OSError`` that names a file (a folder
that cannot be written, a full disk).
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator
from os import PathLike

_ON_STOP: list[Callable[[], None]] = []


class FwstabError(Exception):
    """Base class of the errors fwstab reports to users."""


class InputError(FwstabError):
    """Bad user input: ``str(err)`` is ``"<path>: <problem>"`` (or just the problem without a path)."""

    def __init__(self, path: str | PathLike[str] | None, problem: str) -> None:
        self.path = None if path is None else str(path)
        self.problem = " ".join(str(problem).split())  # keep it on one line
        super().__init__(self.problem if self.path is None else f"{self.path}: {self.problem}")


class Terminated(BaseException):
    """Raised in the main thread by the apps' SIGTERM handler (:func:`stop_on_sigterm`), so that every
    ``finally`` / context manager on the way out runs (temporaries removed, nothing half-written left) — a
    ``BaseException`` like :class:`KeyboardInterrupt`, so ``except Exception`` blocks do not swallow it."""


def stop_on_sigterm() -> None:
    """In the main thread: SIGTERM raises :class:`Terminated` (Python's default would end the process at once,
    leaving its temporaries)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return

    def handler(signum: int, frame: object) -> None:
        raise Terminated()

    signal.signal(signal.SIGTERM, handler)


def on_stop(hook: Callable[[], None]) -> None:
    """Run ``hook`` when a signal or Ctrl-C stops an app (:func:`cli_errors`), after the ``finally`` blocks on
    the way out: for what a signal landing between two statements of one can leave (a temporary created but not
    yet handed to the code that removes it)."""
    if hook not in _ON_STOP:
        _ON_STOP.append(hook)


def _stopped() -> None:
    import signal
    import threading

    main = threading.current_thread() is threading.main_thread()
    # a second signal must not cut the clean-up short
    held = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
    try:
        for hook in _ON_STOP:
            with contextlib.suppress(Exception):
                hook()
    finally:
        for s, h in held.items():
            signal.signal(s, h)


@contextlib.contextmanager
def cli_errors() -> Iterator[None]:
    """Turn :class:`FwstabError` into a one-line message on stderr and exit status 2; an interrupt (Ctrl-C) or
    SIGTERM into one line and status 130 / 143, after the outputs' temporaries were removed on the way out."""
    try:
        yield
    except FwstabError as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    except OSError as err:  # a path the user gave that cannot be read or written (permissions, disk full, ...)
        where = f"{err.filename}: " if err.filename is not None else ""
        print(f"error: {where}{err.strerror or err}", file=sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        _stopped()
        print("error: interrupted (Ctrl-C): stopped; the outputs of this run were not written", file=sys.stderr)
        raise SystemExit(130) from None
    except Terminated:
        _stopped()
        print("error: stopped by SIGTERM; the outputs of this run were not written", file=sys.stderr)
        raise SystemExit(143) from None

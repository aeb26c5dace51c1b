"""The apps' console for the library's log records.

Library code never prints: it logs through ``logging.getLogger(__name__)`` (every logger is below ``fwstab``),
so a Python caller silences, filters or captures it as with any library (``logging.getLogger("fwstab")``).
The apps (:mod:`fwstab.apps.hydra_app`) install :class:`ConsoleHandler` on the ``fwstab`` logger: an INFO
record is a line on stdout as it is (``wrote out.mp4: 240 frames ...``), a WARNING or worse a line on stderr
``warning: <message>`` (``error:`` for ERROR), coloured by rich when stderr is a terminal. Records do not
propagate to the root logger, whose handlers (Hydra's, Lightning's) would print them a second time.
"""

from __future__ import annotations

import contextlib
import logging
import sys
from collections.abc import Iterator
from typing import ClassVar

LOGGER = "fwstab"


class ConsoleHandler(logging.Handler):
    """INFO -> stdout, WARNING and above -> stderr with a lower-case level prefix (rich styling on a tty)."""

    STYLE: ClassVar[dict[str, str]] = {"warning": "yellow", "error": "bold red", "critical": "bold red"}

    def emit(self, record: logging.LogRecord) -> None:
        try:
            msg = self.format(record)
            if record.levelno < logging.WARNING:
                print(msg, file=sys.stdout, flush=True)
                return
            level = "error" if record.levelno >= logging.ERROR else "warning"
            if sys.stderr.isatty():
                from rich.console import Console
                from rich.text import Text

                line = Text(f"{level}:", style=self.STYLE[level])
                line.append(f" {msg}")
                Console(stderr=True, soft_wrap=True, highlight=False).print(line)
            else:
                print(f"{level}: {msg}", file=sys.stderr, flush=True)
        except Exception:  # a broken pipe or closed stream must not turn a log line into a traceback
            self.handleError(record)


def install_console(level: int = logging.INFO) -> logging.Logger:
    """Route the ``fwstab`` loggers to a :class:`ConsoleHandler` (once; idempotent) at ``level``."""
    log = logging.getLogger(LOGGER)
    if not any(isinstance(h, ConsoleHandler) for h in log.handlers):
        log.addHandler(ConsoleHandler())
    log.setLevel(level)
    log.propagate = False
    return log


@contextlib.contextmanager
def console_logging(level: int = logging.INFO) -> Iterator[logging.Logger]:
    """:func:`install_console` for the duration of a ``with`` block, the ``fwstab`` logger restored after (an app
    run inside another program, e.g. a test)."""
    log = logging.getLogger(LOGGER)
    saved = (list(log.handlers), log.level, log.propagate)
    try:
        yield install_console(level)
    finally:
        log.handlers[:], log.level, log.propagate = saved[0], saved[1], saved[2]

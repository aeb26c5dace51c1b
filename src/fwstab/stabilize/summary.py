"""The summary of a batch (:mod:`fwstab.stabilize.batch`): one :class:`FlightRow` per flight, written as
``summary.csv`` and ``summary.md`` (:data:`COLUMNS`)."""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from fwstab.io.atomic import write_text_atomic

SUMMARY_CSV, SUMMARY_MD = "summary.csv", "summary.md"


@dataclass
class FlightRow:
    """One row of the summary (:data:`COLUMNS`); numbers None where they do not apply (a failed flight)."""

    input: str
    log: str = ""
    output: str = ""
    method: str = ""
    status: str = "failed"
    frames: int | None = None
    zoom_mean: float | None = None
    zoom_max: float | None = None
    sync_offset_ms: float | None = None
    sync_confidence: float | None = None
    notes: int | None = None
    seconds: float | None = None
    error: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


#: the summary's columns (:class:`FlightRow`'s fields): ``zoom_*`` 1 = no crop; ``sync_offset_ms`` the IMU offset
#: the warp used (``t_video = t_imu + offset``) and ``sync_confidence`` its estimate's (0..1; empty when the
#: offset was given or read from meta.yaml); ``notes`` the number of the run's notes and warnings; ``seconds`` the
#: flight's wall time; ``error`` a failed flight's one-line error
COLUMNS = tuple(f.name for f in fields(FlightRow))


def _cell(row: FlightRow, key: str) -> str:
    v = getattr(row, key)
    if v is None:
        return ""
    if key in ("zoom_mean", "zoom_max"):
        return f"{v:.4f}"
    if key == "sync_offset_ms":
        return f"{v:+.2f}"
    if key == "sync_confidence":
        return f"{v:.2f}"
    if key == "seconds":
        return f"{v:.1f}"
    return str(v)


def summary_counts(rows: Iterable[FlightRow]) -> str:
    """``"3 flights: 2 ok, 1 failed"`` (and ``, n interrupted`` when any were)."""
    rows = list(rows)
    ok, failed = sum(r.ok for r in rows), sum(r.status == "failed" for r in rows)
    line = f"{len(rows)} flight{'s' if len(rows) != 1 else ''}: {ok} ok, {failed} failed"
    interrupted = len(rows) - ok - failed
    return line + (f", {interrupted} interrupted" if interrupted else "")


def summary_csv(rows: Iterable[FlightRow]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_cell(r, k) for k in COLUMNS])
    return buf.getvalue()


def summary_markdown(rows: Iterable[FlightRow]) -> str:
    rows = list(rows)

    def esc(s: str) -> str:
        return s.replace("\\", "\\\\").replace("|", "\\|")

    lines = [summary_counts(rows), "", "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(esc(_cell(r, k)) for k in COLUMNS) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_summary(out: str | os.PathLike[str], rows: list[FlightRow]) -> tuple[Path, Path]:
    """``<out>/summary.csv`` and ``<out>/summary.md`` (atomically, replacing a previous batch's)."""
    out = Path(out)
    write_text_atomic(out / SUMMARY_CSV, summary_csv(rows))
    write_text_atomic(out / SUMMARY_MD, summary_markdown(rows))
    return out / SUMMARY_CSV, out / SUMMARY_MD


def read_summary(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The rows of a ``summary.csv`` as dicts of strings (empty cells ``""``)."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@dataclass(frozen=True)
class BatchSummary:
    """The rows of a finished batch and the summary files written for it."""

    rows: list[FlightRow]
    csv: Path
    markdown: Path

    @property
    def failed(self) -> list[FlightRow]:
        return [r for r in self.rows if not r.ok]

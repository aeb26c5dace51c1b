"""What a live run measures: per frame, arrival to output; the rich status line; the end-of-run report.

A frame's **latency** is from its arrival (:mod:`fwstab.live.video`: its packet off the demuxer, or a replay's
scheduled end of readout) to the moment its encoded packet has been handed to the muxer (written to the
file, the pipe or the socket). The status line (on a terminal, or with ``FWSTAB_PROGRESS=1``) shows frames,
the output rate, the latency median / p99 over the last few seconds, the IMU counters and the offset in use;
:meth:`LiveStats.summary` is the report's figures over the whole run.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class LiveStats:
    fps: float
    lookahead: int
    latency: list[float] = field(default_factory=list)  # s, per output frame
    frames_in: int = 0
    frames_out: int = 0
    started: float = field(default_factory=time.monotonic)
    ended: float | None = None
    cpu0: float = field(default_factory=time.process_time)
    cpu_s: float | None = None  # the process's CPU time (all threads) over the run
    end: str = "end"  # end | stall | interrupted (SIGINT) | interrupted (SIGTERM) | error: ...
    offsets: list[float] = field(default_factory=list)  # s, the offset each frame used
    sync_notes: list[str] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def add(self, latency: float) -> None:
        with self.lock:
            self.latency.append(float(latency))
            self.frames_out += 1

    @staticmethod
    def figures(lat: np.ndarray) -> tuple[float, float, float]:
        if not len(lat):
            return float("nan"), float("nan"), float("nan")
        return float(np.median(lat)), float(np.percentile(lat, 99)), float(lat.max())

    def recent(self, seconds: float = 5.0) -> tuple[float, float]:
        with self.lock:
            n = max(1, int(seconds * self.fps))
            lat = np.asarray(self.latency[-n:])
        med, p99, _ = self.figures(lat)
        return med, p99

    @property
    def budget_s(self) -> float:
        """The latency target: the look-ahead's frames plus 15 ms."""
        return self.lookahead / self.fps + 0.015

    def summary(self) -> dict[str, Any]:
        lat = np.asarray(self.latency)
        med, p99, worst = self.figures(lat)
        wall = (self.ended or time.monotonic()) - self.started
        return {
            "frames_in": self.frames_in,
            "frames_out": self.frames_out,
            "dropped": self.frames_in - self.frames_out,
            "seconds": wall,
            "fps_out": self.frames_out / wall if wall > 0 else float("nan"),
            "latency_median_ms": med * 1e3,
            "latency_p99_ms": p99 * 1e3,
            "latency_max_ms": worst * 1e3,
            "budget_ms": self.budget_s * 1e3,
            "cpu_ms_per_frame": (self.cpu_s or time.process_time() - self.cpu0) / max(self.frames_out, 1) * 1e3,
            "within_budget": bool(p99 <= self.budget_s) if len(lat) else False,
            "end": self.end,
        }


class StatusLine:
    """A rich status line refreshed a few times a second while the run lasts (on a terminal, or with
    ``FWSTAB_PROGRESS=1``; else nothing: the report comes at the end). ``text()`` builds the line."""

    def __init__(self, text: Any, enabled: bool | None = None) -> None:
        self.text = text
        show = sys.stderr.isatty() or os.environ.get("FWSTAB_PROGRESS") == "1"
        self.enabled = show if enabled is None else bool(enabled)
        self._live: Any = None

    def __enter__(self) -> StatusLine:
        if self.enabled:
            from rich.console import Console
            from rich.live import Live

            self._live = Live(self.text(), console=Console(stderr=True), refresh_per_second=4, transient=False)
            self._live.__enter__()
        return self

    def update(self) -> None:
        if self._live is not None:
            self._live.update(self.text())

    def __exit__(self, *exc: Any) -> None:
        if self._live is not None:
            self._live.update(self.text())
            self._live.__exit__(None, None, None)

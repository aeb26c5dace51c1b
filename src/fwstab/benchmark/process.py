"""Whole-process timing: complete ``fwstab stabilize`` processes against the ``ffmpeg``
CLI re-encoding the same clip with the same encoder settings (what a user compares with), alternating, with
medians over repeats. Called by ``fwstab benchmark throughput process=true`` (this table first,
then the decode -> warp -> encode loop table).

Jobs (each a fresh process, wall clock from fork to exit, peak RSS of the process from ``wait4`` in a small
launcher process, so it is the job's own):

- ``ffmpeg``: ``ffmpeg -y -loglevel error -i <video> -an -c:v libx264 -preset P -crf C <out>`` (no audio:
  the synthetic clips have none);
- ``stabilize (offset known)``: ``fwstab stabilize input=<clip> method=<m> time_offset=<the clip's
  meta.yaml offset> encoder.preset=P encoder.crf=C`` (everything else the app's defaults: path plot on);
- ``stabilize (sync=auto)``: the same without ``time_offset`` (the offset estimated from optical flow);
- ``stabilize (method=model)``: the shipped weights, ``sync=auto``.

``ratio`` = ffmpeg's wall time over the job's, per repeat (the ffmpeg run of the same repeat), then the median:
1.0 = as fast as the CLI transcode.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

from fwstab.errors import InputError
from fwstab.io.ffmpeg import find_ffmpeg

JOBS = ("ffmpeg", "offset_known", "sync_auto", "model")
LABELS = {
    "ffmpeg": "ffmpeg CLI (decode + encode)",
    "offset_known": "stabilize, offset known",
    "sync_auto": "stabilize, sync=auto",
    "model": "stabilize, method=model (sync=auto)",
}
#: the ratios to the CLI a whole process aims at (offset known, sync=auto, the learned pipeline)
TARGETS = {"offset_known": 0.75, "sync_auto": 0.68, "model": 0.45}


#: runs one job and prints ``wall cpu maxrss_kb``: a small launcher forks it, so the job's peak RSS is its own
#: (a child forked straight from this process would count this process's pages up to its exec)
_LAUNCHER = """
import os, sys, time
t0 = time.perf_counter()
pid = os.fork()
if pid == 0:
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        os.execvp(sys.argv[1], sys.argv[1:])
    finally:
        os._exit(127)
_, status, ru = os.wait4(pid, 0)
wall = time.perf_counter() - t0
print(wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss, os.waitstatus_to_exitcode(status))
"""


def _timed(args: list[str], cwd: Path) -> tuple[float, float, float]:
    """``(wall s, CPU s of the process and its children, peak RSS MB)`` of one process run to completion
    (wall and CPU from fork to exit, measured by :data:`_LAUNCHER`)."""
    p = subprocess.run([sys.executable, "-c", _LAUNCHER, *args], cwd=cwd, capture_output=True, text=True)
    fields = p.stdout.split()
    code = int(fields[3]) if len(fields) == 4 else p.returncode
    if code != 0:
        tail = " ".join(p.stderr.strip().splitlines()[-2:])
        raise InputError(None, f"benchmark process {args[0]} ... failed (exit {code}): {tail}")
    wall, cpu, rss_kb = (float(f) for f in fields[:3])
    return wall, cpu, rss_kb / 1024.0


def job_args(job: str, clip: Path, out: Path, work: Path, cfg: Any) -> list[str]:
    """The command line of one job."""
    if job == "ffmpeg":
        exe, why = find_ffmpeg("ffmpeg", ("scale",))
        if exe is None:
            raise InputError(None, f"process=true needs the ffmpeg CLI: {why}")
        video = str(clip / "video.mp4")
        enc = ["-c:v", "libx264", "-preset", str(cfg.preset), "-crf", str(cfg.crf)]
        return [exe, "-y", "-loglevel", "error", "-i", video, "-an", *enc, str(out)]
    meta = yaml.safe_load((clip / "meta.yaml").read_text())
    args = [
        sys.executable,
        "-m",
        "fwstab.stabilize",
        f"input={clip}",
        f"out={out}",
        "overwrite=true",
        f"encoder.preset={cfg.preset}",
        f"encoder.crf={cfg.crf}",
        "hydra.output_subdir=null",
        f"hydra.run.dir={work / 'hydra'}",
    ]
    if job == "offset_known":
        args += [f"method={cfg.stabilize_method}", f"time_offset={float(meta.get('time_offset', 0.0))}"]
    elif job == "sync_auto":
        args += [f"method={cfg.stabilize_method}"]
    elif job == "model":
        args += ["method=model"]
    else:
        raise InputError(None, f"unknown process job {job!r}")
    return args + [str(o) for o in (cfg.get("stabilize_overrides") or [])]


def run_processes(clip: Path, cfg: Any) -> dict[str, Any]:
    """Every job of ``cfg.process_jobs`` (default all of :data:`JOBS`), ``cfg.repeats`` times alternating."""
    jobs = [str(j) for j in (cfg.process_jobs or JOBS)]
    unknown = sorted(set(jobs) - set(JOBS))
    if unknown:
        raise InputError(None, f"process_jobs: unknown job(s) {unknown} (known: {', '.join(JOBS)})")
    if "ffmpeg" not in jobs:
        jobs = ["ffmpeg", *jobs]
    work = Path(cfg.work_dir).resolve()
    work.mkdir(parents=True, exist_ok=True)
    runs: dict[str, list[dict[str, float]]] = {j: [] for j in jobs}
    for k in range(max(1, int(cfg.repeats))):
        for j in jobs:
            out = work / f"process-{j}.mp4"
            args = job_args(j, clip.resolve(), out, work, cfg)
            wall, cpu, rss = _timed(args, work)
            for side in (out, out.with_name(f"{out.stem}.path.png"), out.with_name(f"{out.stem}.path.npz")):
                side.unlink(missing_ok=True)
            runs[j].append({"seconds": wall, "cpu_seconds": cpu, "max_rss_mb": rss})
            print(f"[{k + 1}/{cfg.repeats}] process {j}: {wall:.2f} s, {rss:.0f} MB", flush=True)
    return medians_with_ratios(runs, "ffmpeg", lambda b, r: b["seconds"] / r["seconds"])


def medians_with_ratios(runs: dict[str, list[dict[str, Any]]], base: str, ratio) -> dict[str, Any]:
    """Per job the median of each numeric field over its repeats (other fields: the first run's); for every
    job but ``base`` also ``ratios`` (``ratio(base run, job run)`` per repeat, the base run of the same
    repeat) and their median ``ratio``; ``runs`` kept as is."""
    med: dict[str, Any] = {}
    for job, rs in runs.items():
        m = {k: statistics.median(r[k] for r in rs) if isinstance(rs[0][k], int | float) else rs[0][k] for k in rs[0]}
        if job != base:
            m["ratios"] = [ratio(b, r) for b, r in zip(runs[base], rs, strict=True)]
            m["ratio"] = statistics.median(m["ratios"])
        med[job] = m
    med["runs"] = runs
    return med


def print_process_table(s: dict[str, Any], frames: int, title: str) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"whole process: {title}")
    for col in ("job", "wall s", "fps", "x ffmpeg CLI", "target", "CPU s", "peak RSS (MB)"):
        t.add_column(col, justify="right")
    for j in JOBS:
        if j not in s:
            continue
        m = s[j]
        ratio = "1.00" if j == "ffmpeg" else f"{m['ratio']:.2f}"
        target = "" if j == "ffmpeg" else f">= {TARGETS[j]:.2f}"
        t.add_row(
            LABELS[j],
            f"{m['seconds']:.2f}",
            f"{frames / m['seconds']:.1f}",
            ratio,
            target,
            f"{m['cpu_seconds']:.1f}",
            f"{m['max_rss_mb']:.0f}",
        )
    Console(width=160).print(t)
    for j in JOBS[1:]:
        if j in s:
            verdict = "meets" if s[j]["ratio"] >= TARGETS[j] else "misses"
            per = ", ".join(f"{r:.2f}" for r in s[j]["ratios"])
            print(f"{LABELS[j]}: {s[j]['ratio']:.2f}x the ffmpeg CLI ({verdict} >= {TARGETS[j]}; per repeat: {per})")

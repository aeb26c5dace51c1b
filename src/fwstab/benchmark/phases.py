"""``fwstab benchmark phases``: wall and CPU time of each phase of one ``fwstab stabilize`` run, in this process.

Examples::

    fwstab benchmark phases input=data/bench/architecture-1920x1080-60fps-20s-seed1 out=o.mp4
    fwstab benchmark phases input=data/bench/architecture-1920x1080-60fps-20s-seed1 out=o.mp4 method=model \
        overwrite=true

The arguments are ``fwstab stabilize``'s (``conf/stabilize.yaml``; ``sync=auto`` is its default: give
``time_offset=`` for a known offset). The run is the app's own (:func:`fwstab.apps.stabilize.stabilize`) with
each phase's function wrapped by a timer while it runs (:data:`PHASES`): loading the source, the sync with its
flow pass, the camera path (every plan, the zoom limit's re-plans included), the zoom guard, the zoom with the
zoom limit, the transcode (decode, warp, encode), the path plot and file, and for ``method=model`` its
preparation and the network. Phases nest (the sync holds its flow pass, the zoom holds its re-plans), so their
times overlap. ``start-up`` is the time from the process start to the run (interpreter, imports, Hydra), on
Linux. Printed per phase: calls, first start (s since the process start), wall and CPU seconds (all threads);
JSON ``{"total_s", "phases": [...]}`` to ``report=`` (else ``benchmark_phases.json`` in the run's folder).
"""

from __future__ import annotations

import importlib
import json
import logging
import os
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import hydra_app
from fwstab.apps.stabilize import stabilize
from fwstab.benchmark.pathlevel import print_table
from fwstab.errors import InputError
from fwstab.io.atomic import write_text_atomic

log = logging.getLogger(__name__)

#: (module, attribute path, label): the functions timed while the run lasts
PHASES = (
    ("fwstab.stabilize.api", "load_source", "load the source"),
    ("fwstab.stabilize.api", "synced_source", "sync and IMU coverage"),
    ("fwstab.stabilize.autosync", "flow_band_rotations", "sync flow pass"),
    ("fwstab.methods.model", "Model.prepared_sync", "model preparation"),
    ("fwstab.methods.model", "Model.prepared_pairs", "model preparation (with the sync's pairs)"),
    ("fwstab.methods.model", "Model.outputs", "network"),
    ("fwstab.stabilize.api", "plan_levelled", "camera path"),
    ("fwstab.stabilize.api", "guard_zoom", "zoom guard"),
    ("fwstab.stabilize.api", "fit_zoom_limit", "zoom (with the zoom limit)"),
    ("fwstab.stabilize.api", "transcode", "transcode: decode, warp, encode"),
    ("fwstab.smoothing.plots", "path_plot", "path plot"),
    ("fwstab.metrics.evaluate", "save_virtual_path", "path file"),
)


def process_age() -> tuple[float, float] | None:
    """``(wall s, CPU s)`` since this process started (Linux ``/proc``), or None where unknown."""
    try:
        ticks = os.sysconf("SC_CLK_TCK")
        start = float(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19]) / ticks
        uptime = float(Path("/proc/uptime").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None
    return uptime - start, time.process_time()


@contextmanager
def timed(module: str, attr: str, label: str, marks: list[dict[str, Any]], t0: float) -> Iterator[None]:
    """``module.attr`` (``Class.method`` allowed) replaced by a timer appending to ``marks`` while the block runs."""
    owner: Any = importlib.import_module(module)
    *path, name = attr.split(".")
    for p in path:
        owner = getattr(owner, p)
    f = owner.__dict__[name] if isinstance(owner, type) else getattr(owner, name)

    def wrapper(*a, **k):
        s, c = time.perf_counter(), time.process_time()
        try:
            return f(*a, **k)
        finally:
            marks.append(
                {"phase": label, "start_s": s - t0, "wall_s": time.perf_counter() - s, "cpu_s": time.process_time() - c}
            )

    setattr(owner, name, wrapper)
    try:
        yield
    finally:
        setattr(owner, name, f)


def summarize(marks: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per phase (in order of first start): calls, first start, total wall and CPU seconds."""
    out: dict[str, dict[str, Any]] = {}
    for m in sorted(marks, key=lambda m: m["start_s"]):
        p = out.setdefault(m["phase"], {"phase": m["phase"], "calls": 0, "start_s": m["start_s"], "wall_s": 0.0})
        p["calls"] += 1
        p["wall_s"] += m["wall_s"]
        p["cpu_s"] = p.get("cpu_s", 0.0) + m["cpu_s"]
    return list(out.values())


def benchmark_phases(cfg: DictConfig) -> dict[str, Any]:
    """Run ``fwstab stabilize`` with the phases timed (module docstring)."""
    node = OmegaConf.to_container(cfg, resolve=False)
    report = node.pop("report", None)
    run_cfg = OmegaConf.create(node)
    age = process_age()
    t0 = time.perf_counter() - (age[0] if age else 0.0)  # the process start, on the perf_counter clock
    marks: list[dict[str, Any]] = []
    if age is not None:
        marks.append(
            {"phase": "start-up (interpreter, imports, Hydra)", "start_s": 0.0, "wall_s": age[0], "cpu_s": age[1]}
        )
    begin, cpu0 = time.perf_counter(), time.process_time()
    with ExitStack() as stack:
        for module, attr, label in PHASES:
            stack.enter_context(timed(module, attr, label, marks, t0))
        stabilize(run_cfg)
    phases = summarize(marks)
    total = time.perf_counter() - t0
    result = {
        "input": str(cfg.input),
        "method": OmegaConf.select(cfg, "method._target_"),
        "run_wall_s": time.perf_counter() - begin,
        "run_cpu_s": time.process_time() - cpu0,
        "total_s": total if age else None,
        "phases": phases,
    }
    body = [[p["phase"], p["calls"], p["start_s"], p["wall_s"], p["cpu_s"]] for p in phases]
    body.append(["the run (after start-up)", 1, begin - t0, result["run_wall_s"], result["run_cpu_s"]])
    print_table(f"phases of fwstab stabilize {cfg.input}", ["phase", "calls", "start s", "wall s", "cpu s"], body)
    _write(report, result)
    return result


def _write(report: str | None, result: dict[str, Any]) -> None:
    if report:
        out = Path(str(report))
    else:
        from hydra.core.hydra_config import HydraConfig

        if not HydraConfig.initialized():
            return
        out = Path(HydraConfig.get().runtime.output_dir) / "benchmark_phases.json"
    if out.is_dir():
        raise InputError(out, "report= is a folder: give a file name")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, json.dumps(result, indent=1) + "\n")
    log.info(f"wrote {out}")


main = hydra_app("benchmark_phases")(benchmark_phases)

if __name__ == "__main__":
    main()

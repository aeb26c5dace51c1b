"""Wall and CPU time of each phase of one ``python -m fwstab.stabilize`` run, in-process:
``python reports/speed-15/phases.py input=<clip> out=o.mp4 ...`` (the app's own arguments; the times start after
the interpreter's own start-up, imports included)."""

# ruff: noqa: E402  (the imports are the first phase timed)
import sys
import time

T0 = time.perf_counter()
marks: list[tuple[str, float, float, float]] = []


def wrap(owner, name: str, label: str) -> None:
    """Time every call of ``owner.name``."""
    f = getattr(owner, name)

    def timed(*a, **k):
        t, c = time.perf_counter(), time.process_time()
        try:
            return f(*a, **k)
        finally:
            marks.append((label, t - T0, time.perf_counter() - t, time.process_time() - c))

    setattr(owner, name, timed)


import fwstab.methods.smoother as smoother
import fwstab.smoothing.plots as plots
import fwstab.stabilize.api as api
import fwstab.stabilize.autosync as autosync
import fwstab.warp.zoom as zoom
from fwstab.methods.model import ModelMethod
from fwstab.stabilize.app import main

marks.append(("imports", 0.0, time.perf_counter() - T0, time.process_time()))
wrap(api, "load_source", "load_source")
wrap(autosync, "clip_flow_rotations", "sync flow")
wrap(api, "_auto_sync", "auto_sync")
wrap(api, "transcode", "transcode")
wrap(zoom.AdaptiveZoom, "__call__", "zoom")
wrap(plots, "path_plot", "path_plot")
wrap(api, "_save_path", "save_path")
wrap(smoother.SmootherMethod, "plan", "plan")
wrap(api, "guard_zoom", "zoom guard")  # method=model (issue 12): its preparation, network and guard
wrap(ModelMethod, "_prepared", "model prep")
wrap(ModelMethod, "corrections", "network")
sys.argv = ["fwstab.stabilize", *sys.argv[1:]]
try:
    main()
except SystemExit:
    pass
end = time.perf_counter() - T0
for label, start, dur, cpu in marks:
    print(f"{label:12s} start {start:6.2f} s  wall {dur:6.2f} s  cpu {cpu:6.2f} s", file=sys.stderr)
print(f"total {end:.2f} s", file=sys.stderr)

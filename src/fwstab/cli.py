"""The ``fwstab`` command: one entry point for every app (``[project.scripts]``; also ``python -m fwstab``).

::

    fwstab stabilize input=flight.mp4 imu=flight.gcsv out=flight-stab.mp4
    fwstab train +ablation=fc_head            fwstab train -m +ablation=fc_head,concat_fusion
    fwstab benchmark                          fwstab benchmark throughput process=true
    fwstab <command> --help                   # the command's options (its Hydra config)

Everything after the command (and, for ``benchmark``, its optional sub-benchmark) is passed to the app
unchanged: Hydra overrides, ``-m`` sweeps, ``--help``, ``--cfg job``. ``python -m fwstab.<command>`` (``-``
spelled ``_``) runs the same app; an app module is imported only when its command runs, so ``fwstab --help``
loads nothing heavy.
"""

from __future__ import annotations

import importlib
import sys

#: command -> (app module, one line of help)
COMMANDS: dict[str, tuple[str, str]] = {
    "stabilize": (
        "fwstab.apps.stabilize",
        "stabilize a video (with its IMU log) or a clip folder -> video, plots, path",
    ),
    "live": ("fwstab.apps.live", "stabilize a live video + IMU stream frame by frame (bounded latency)"),
    "sync": ("fwstab.apps.sync", "the IMU-video time offset (and orientation) of a clip, with a plot"),
    "import": ("fwstab.apps.import_recording", "import a recording (video + log) as a clip folder"),
    "lens": ("fwstab.apps.lens", "search the shipped Gyroflow lens-profile database"),
    "evaluate": ("fwstab.apps.evaluate", "score a stabilized video: stability, distortion, crop, ground truth"),
    "synthesize": ("fwstab.apps.synthesize", "render synthetic clips with exact ground truth"),
    "prepare": ("fwstab.apps.prepare", "optical flow, foreground masks and sync of a dataset (cached)"),
    "train": ("fwstab.apps.train", "train the fusion network (embedded default data when none is given)"),
    "export-weights": ("fwstab.apps.export_weights", "a training checkpoint -> weights-only file"),
    "benchmark": ("fwstab.benchmark.suite", "the paper's tables and figures over a split (sub-benchmarks below)"),
}

#: ``fwstab benchmark <name>`` -> (module, one line of help); ``fwstab benchmark`` alone runs ``suite``
BENCHMARKS: dict[str, tuple[str, str]] = {
    "suite": ("fwstab.benchmark.suite", "every method on a dataset split -> reports/ (the default)"),
    "throughput": ("fwstab.benchmark.throughput", "whole stabilize processes against the ffmpeg CLI"),
    "live": ("fwstab.benchmark.live", "fwstab live's latency on replayed 720p60 / 1080p60 clips, its path quality"),
    "live-gaps": (
        "fwstab.benchmark.live_gaps",
        "fwstab live's real camera across an IMU gap, per bridge, vs the truth",
    ),
    "live-push": ("fwstab.benchmark.live_push", "the live model's per-frame cost alone (push ms, CPU ms per frame)"),
    "training": ("fwstab.benchmark.training", "training-step speed and each loss term's share"),
    "repair": ("fwstab.benchmark.repair", "the gyro repair against the ground truth of faulted clips"),
    "paths": ("fwstab.benchmark.paths", "ground truth of planned paths per clip (no video): attenuation, crop, zoom"),
    "oracle": ("fwstab.benchmark.oracle", "the best ground-truth attenuation any path inside a crop budget reaches"),
    "bands": ("fwstab.benchmark.bands", "each path's residual rate per frequency band (no video)"),
    "floor": ("fwstab.benchmark.floor", "the sensing floor: the jitter a perfect smoother leaves on the gyro path"),
    "sync": ("fwstab.benchmark.sync", "the sync's offset error against the truth by DIS preset, window, pairs"),
    "phases": ("fwstab.benchmark.phases", "wall and CPU time of each phase of one fwstab stabilize run"),
    "exact-stability": (
        "fwstab.benchmark.exact_stability",
        "the paper's stability from exact homographies of rendered paths beside SIFT's",
    ),
    "objective": ("fwstab.benchmark.objective", "the training losses of candidate paths against their ground truth"),
    "robustness": (
        "fwstab.benchmark.robustness",
        "every fault family against the methods: ground-truth attenuation, crop, failures -> reports/robustness",
    ),
}


def usage() -> str:
    width = max(map(len, [*COMMANDS, *BENCHMARKS])) + 2
    lines = ["usage: fwstab <command> [overrides ...] [-m] [--help]", "", "commands:"]
    lines += [f"  {name:<{width}}{text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "fwstab benchmark <name>:"]
    lines += [f"  {name:<{width}}{text}" for name, (_, text) in BENCHMARKS.items()]
    lines += ["", "`fwstab <command> --help` lists a command's options; the README has the guides."]
    return "\n".join(lines)


def resolve(argv: list[str]) -> tuple[str, str, list[str]] | None:
    """``(display name, module, the app's arguments)`` for a command line (without the program name), or None
    when it names no command."""
    if not argv or argv[0] not in COMMANDS:
        return None
    name, rest = argv[0], argv[1:]
    module = COMMANDS[name][0]
    if name == "benchmark" and rest and rest[0] in BENCHMARKS:
        module = BENCHMARKS[rest[0]][0]
        name, rest = f"benchmark {rest[0]}", rest[1:]
    return name, module, rest


def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        raise SystemExit(0)
    found = resolve(argv)
    if found is None:
        print(f"error: unknown command {argv[0]!r}; one of: {', '.join(COMMANDS)} (fwstab --help)", file=sys.stderr)
        raise SystemExit(2)
    name, module, rest = found
    sys.argv = [f"fwstab {name}", *rest]
    importlib.import_module(module).main()


if __name__ == "__main__":
    main()

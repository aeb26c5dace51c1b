"""What a stabilize run writes and what it must never overwrite: the derived outputs beside the video
(``<stem>.sbs<suffix>``, ``<stem>.path.png``: :func:`draw_path_plot`), the refusal of outputs that are inputs or
exist without ``overwrite``, and every file a run reads (:func:`run_inputs`)."""

from __future__ import annotations

import os
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

from fwstab.data.cache import dataset_root_of
from fwstab.data.source import Source
from fwstab.errors import InputError
from fwstab.io.safety import check_not_inputs, inputs_in_folder
from fwstab.methods.contract import WarpPlan
from fwstab.stabilize.options import StabilizeOptions


def derived_outputs(out: Path, side_by_side: bool, path_plot: bool) -> tuple[Path | None, Path | None]:
    """``(<stem>.sbs<suffix>, <stem>.path.png)`` beside ``out`` (None when not asked for)."""
    sbs = out.with_name(f"{out.stem}.sbs{out.suffix or '.mp4'}") if side_by_side else None
    png = out.with_name(f"{out.stem}.path.png") if path_plot else None
    return sbs, png


def check_outputs(video: Path, outs: list[Path | None], overwrite: bool, inputs: list[Path | None] = ()) -> None:
    """Refuse outputs that are the input video or any other input of the run (by path and by inode: links),
    that exist without ``overwrite``, or that are folders."""
    for o in outs:
        if o is None:
            continue
        if o.resolve() == video.resolve() or (o.exists() and os.path.samefile(o, video)):
            raise InputError(o, "the output path is the input video: choose another out=")
    check_not_inputs(outs, [video, *inputs])
    for o in outs:
        if o is None:
            continue
        if o.exists() and o.is_dir():
            raise InputError(o, "the output path is a folder")
        if o.exists() and not overwrite:
            raise InputError(o, "output exists (pass overwrite=true to replace it)")


def run_inputs(source: Any, src: Source | None, opts: StabilizeOptions, method: Any) -> list[Path | None]:
    """Every file this run reads, none of which an output may replace: a clip folder's files (and its
    dataset's ``dataset.yaml``), the IMU log, a lens file, the method's checkpoint."""
    ins: list[Path | None] = []
    if src is not None:
        ins += [src.video, src.imu_path]
        if not isinstance(source, Source) and Path(source).is_dir():
            ins += inputs_in_folder(src.clip.dir)
            root = dataset_root_of(src.clip.dir)
            ins += [root / "dataset.yaml"] if root is not None else []
    for p in (opts.imu, opts.lens if isinstance(opts.lens, str | os.PathLike) else None):
        ins.append(Path(p) if p is not None else None)
    ckpt = getattr(method, "checkpoint", None)
    ins.append(Path(ckpt) if isinstance(ckpt, str | os.PathLike) else None)
    return ins


def draw_path_plot(png: Path, src: Source, name: str, plan: WarpPlan) -> None:
    """The run's path plot (:func:`fwstab.smoothing.plots.path_plot`) of ``plan`` for method ``name``, on the
    video's time from its first frame, the gyro's repaired spans shaded."""
    from fwstab.smoothing.plots import path_plot

    t0 = float(src.t_start[0])  # (a log's own clock may be epoch time)
    marked = tuple((a - t0, b - t0) for a, b in src.repaired_spans)
    title = f"{src.video.name}: {name}"
    path_plot(png, plan.t - t0, plan.plot_real, plan.plot_virtual, plan.plot_intended, title=title, marked=marked)


def draw_path_plot_beside(png: Path, src: Source, name: str, plan: WarpPlan) -> Future:
    """:func:`draw_path_plot` in a thread of its own, from now: the plot (~0.8 s of matplotlib's import and
    drawing, on one core) overlaps the transcode instead of following it; the future's ``result()`` waits
    for it and raises what it raised."""
    pool = ThreadPoolExecutor(1, thread_name_prefix="fwstab-plot")
    try:
        return pool.submit(draw_path_plot, png, src, name, plan)
    finally:
        pool.shutdown(wait=False)

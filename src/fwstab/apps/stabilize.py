r"""``fwstab stabilize input=<clip dir | video | folder | glob> method=<name> out=<file.mp4 | folder>`` (SPEC 5.8, 9).

Examples::

    fwstab stabilize input=data/synth-small/clips/roll-0000 out=roll.mp4
    fwstab stabilize input=data/synth-small/clips/roll-0000 method=plain3d warp/zoom=fixed \
        side_by_side=true out=roll-plain3d.mp4
    fwstab stabilize input=flight.mp4 imu=gyro.csv lens=walksnail.json out=flight-stab.mp4
    fwstab stabilize input=flight.mp4 method=vidstab out=flight-vidstab.mp4   # needs ffmpeg

Many flights (a batch)::

    fwstab stabilize input=flights/ out=stabilized/             # one flight after another
    fwstab stabilize 'input=flights/*.mp4' out=stabilized/ hydra/launcher=joblib hydra.launcher.n_jobs=2
    fwstab stabilize input=data/my-dataset out=stabilized/ hydra/launcher=slurm   # one Slurm job per flight

A folder without ``meta.yaml`` (videos with their logs beside them, clip folders, or a dataset root) or a glob is
a batch: every video and clip folder in it is stabilized into ``<out>/<name>.mp4`` (with its ``.path.npz``,
``.path.png``, ``.sbs.mp4`` beside it), one Hydra job per flight, so any Hydra launcher runs them (the basic one,
one after another, when none is given; ``-m`` is implied). A video's log is the file beside it with its stem and
an extension ``.gcsv .csv .bbl .bfl .bin .log`` (``flight1.mp4`` + ``flight1.gcsv``); without one, the video's
own motion data (GoPro, Sony, Insta360, DJI, ...). ``imu=`` is refused in a batch; ``lens=``, ``orientation=``,
``readout=``, ``time_offset=`` and every other option apply to all flights (``lens=`` only to videos: refused
when the batch holds clip folders). A flight that fails (an unreadable video, no log, ...) is a failed row with
its one-line error and the others go on. At the end ``<out>/summary.csv`` and ``<out>/summary.md`` (input, log,
output, method, status, frames, zoom mean / max, sync offset and confidence, notes, seconds, error) and a table
on the console; exit status 0 when every flight is ok, 1 when any failed, 130 when interrupted (Ctrl-C: the
flights in progress leave no partial output), 2 when the command itself is refused. Should the launching process
die (a cluster login session lost), the finished flights' rows stay in ``<out>/.fwstab-batch/<id>/`` and the same
command with ``batch.id=<id>`` (Hydra prints it with each job) writes their summary. The rules in detail:
:mod:`fwstab.stabilize.batch`.

The app only composes: ``cfg.method`` -> a method (:func:`fwstab.methods.build_method`), the other keys ->
:class:`~fwstab.stabilize.options.StabilizeOptions`, then :func:`~fwstab.stabilize.api.stabilize_source`
(what it does, its outputs and its bad-input rules are described there).
"""

from __future__ import annotations

import gc
import logging
import sys

from omegaconf import DictConfig, OmegaConf, open_dict

from fwstab.apps.hydra_app import _first_values, _overrides_start, compose_config, hydra_app
from fwstab.errors import InputError, cli_errors
from fwstab.methods import ExternalMethod, Method, build_method
from fwstab.stabilize.api import StabilizeResult, stabilize_source
from fwstab.stabilize.batch import Batch, Flight, batch_kind, finish_batch, one_line, plan_batch, stabilize_flight
from fwstab.stabilize.options import StabilizeOptions, options_from_config
from fwstab.stabilize.summary import BatchSummary, FlightRow, summary_counts
from fwstab.utils.console import install_console

log = logging.getLogger(__name__)


def stabilize(cfg: DictConfig) -> StabilizeResult | BatchSummary | FlightRow:
    """Stabilize ``cfg.input`` to ``cfg.out`` (see ``conf/stabilize.yaml``): one clip folder or video, or a
    batch (then one flight after another in this process, and its :class:`BatchSummary`); with ``batch.id`` /
    ``batch.item`` set (by the batch mode's multirun) the one flight of that batch, and its row; with
    ``batch.id`` alone, the summary of that batch's finished flights (its launching process died)."""
    for key in ("input", "out"):
        if OmegaConf.is_missing(cfg, key) or cfg[key] in (None, ""):
            raise InputError(None, f"{key}=<path> is required")
    job = cfg.get("batch") or {}
    if job.get("item") is not None:
        return stabilize_batch_item(cfg)
    if batch_kind(str(cfg.input)) is not None and job.get("id") is not None:
        summary = finish_batch(Batch.load(cfg.out, str(job["id"])))  # a batch whose launching process died
        show_summary(summary)
        return summary
    if batch_kind(str(cfg.input)) is not None:
        return stabilize_batch(cfg)
    options = options_from_config(cfg)
    method = build_method(cfg.method)
    # a one-shot process: what is alive now (modules, the method) lives to the end; frozen, the collector no
    # longer walks it on every full collection the transcode's short-lived objects trigger
    gc.freeze()
    return stabilize_source(str(cfg.input), method, str(cfg.out), options)


def plan(cfg: DictConfig, label: str | None = None) -> Batch:
    """The batch ``cfg`` describes (:func:`~fwstab.stabilize.batch.plan_batch`), its options and method checked
    first, so that a mistake shared by every flight is one error line before anything runs (``label``: the
    method's name in the summary)."""
    options = options_from_config(cfg)
    method = build_method(cfg.method)
    return plan_batch(str(cfg.input), str(cfg.out), options, label or _method_label(method))


def _method_label(method: Method | ExternalMethod) -> str:
    """The method's name in the summary: the ``method=`` choice when Hydra runs the job, else its class's."""
    from hydra.core.hydra_config import HydraConfig

    if HydraConfig.initialized():
        choice = HydraConfig.get().runtime.choices.get("method")
        if choice:
            return str(choice)
    return str(getattr(method, "name", type(method).__name__))


def _run_flight(cfg: DictConfig, batch: Batch, flight: Flight) -> FlightRow:
    k, n = flight.index + 1, len(batch.flights)
    log.info(f"flight {k}/{n}: {flight.input} -> {flight.out_shown}")
    try:
        method, options = build_method(cfg.method), options_from_config(cfg)
    except Exception as err:  # checked when planned: seen here only when the job's config differs
        row = FlightRow(flight.input, error=one_line(err))
    else:
        row = stabilize_flight(flight, method, options, _method_label(method))
    batch.record(flight.index, row)
    if row.ok:
        zoom = "" if row.zoom_mean is None else f", zoom mean {row.zoom_mean:.3f} max {row.zoom_max:.3f}"
        log.info(f"flight {k}/{n} ok in {row.seconds:.1f} s: {row.output}, {row.frames} frames{zoom}")
    else:
        log.error(f"flight {k}/{n} failed: {row.error}")
    return row


def stabilize_batch_item(cfg: DictConfig) -> FlightRow:
    """One flight of a planned batch (``batch.id``, ``batch.item``: a job of the batch's multirun); its row is
    recorded in the batch's state whatever happens to the other jobs."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.utils import to_absolute_path

    out = to_absolute_path(str(cfg.out)) if HydraConfig.initialized() else str(cfg.out)  # hydra.job.chdir=true
    batch = Batch.load(out, str(cfg.batch.id))
    item = int(cfg.batch.item)
    if not 0 <= item < len(batch.flights):
        raise InputError(None, f"batch.item {item} is not a flight of batch {batch.id} ({len(batch.flights)} flights)")
    return _run_flight(cfg, batch, batch.flights[item])


def stabilize_batch(cfg: DictConfig) -> BatchSummary:
    """A batch in this process, one flight after another (the command line runs it through Hydra's launcher
    instead: :func:`main`); the summary written and shown."""
    batch = plan(cfg)
    try:
        for f in batch.pending:
            _run_flight(cfg, batch, f)
    except KeyboardInterrupt:
        show_summary(finish_batch(batch, interrupted=True))
        raise
    summary = finish_batch(batch)
    show_summary(summary)
    return summary


def show_summary(summary: BatchSummary) -> None:
    """The summary as a table on the console (rich), each failed flight's error under it, and where the summary
    files are."""
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    rows = summary.rows
    table = Table(title=summary_counts(rows), title_justify="left")
    table.add_column("input", overflow="fold")
    table.add_column("status", no_wrap=True, min_width=len("interrupted"))
    for name in ("frames", "zoom", "max", "sync ms", "conf", "notes", "s"):
        table.add_column(name, justify="right", no_wrap=True)

    def num(v, fmt: str) -> str:
        return "" if v is None else format(v, fmt)

    for r in rows:
        style = "green" if r.ok else "red"
        table.add_row(
            Text(r.input),
            Text(r.status, style=style),
            num(r.frames, "d"),
            num(r.zoom_mean, ".3f"),
            num(r.zoom_max, ".3f"),
            num(r.sync_offset_ms, "+.1f"),
            num(r.sync_confidence, ".2f"),
            num(r.notes, "d"),
            num(r.seconds, ".1f"),
        )
    console = Console(highlight=False)
    console.print(table)
    for r in summary.failed:
        if r.error:
            console.print(Text.assemble((r.status, "red"), f": {r.error}"), soft_wrap=True)
    print(f"summary: {summary.csv}, {summary.markdown}", flush=True)


def method_and_options(overrides: list[str] | tuple[str, ...] = ()) -> tuple[Method | ExternalMethod, StabilizeOptions]:
    """The method and options the app composes for ``overrides`` (Hydra syntax: ``method=plain3d``,
    ``warp/zoom=fixed``, ``encoder.crf=20``; no ``input``/``out``), for Python callers that take their
    settings from ``conf/stabilize.yaml``."""
    cfg = compose_config("stabilize", list(overrides))
    return build_method(cfg.method), options_from_config(cfg)


def options_for(overrides: list[str] | tuple[str, ...] = ()) -> StabilizeOptions:
    """The options alone (no method built), as :func:`method_and_options` composes them."""
    return options_from_config(compose_config("stabilize", list(overrides)))


_hydra_main = hydra_app("stabilize")(stabilize)

#: command-line options that only print (help, the config): never a batch
_PRINT_ONLY = {"--help", "-h", "--hydra-help", "--info", "-i", "--cfg", "-c", "--shell-completion", "-sc"}


def launch_plan(argv: list[str]) -> tuple[Batch, bool] | None:
    """``(batch, run)``: the batch the command line ``argv`` (without the program name) asks for, planned
    (``run`` True), or, with ``batch.id`` given, an earlier batch to collect (``run`` False); None when it asks
    for one clip folder or video (or its config does not compose: the app reports that as ever)."""
    if any(a in _PRINT_ONLY for a in argv):
        return None
    args = [a for a in argv if not a.startswith("-")]
    try:
        cfg = compose_config("stabilize", _first_values(args), return_hydra_config=True)
    except Exception:  # reported by the app itself, on one line
        return None
    label = cfg.hydra.runtime.choices.get("method")
    with open_dict(cfg):
        del cfg["hydra"]
    if any(OmegaConf.is_missing(cfg, k) or cfg[k] in (None, "") for k in ("input", "out")):
        return None
    if cfg.batch.item is not None or batch_kind(str(cfg.input)) is None:
        return None
    if cfg.batch.id is not None:
        return Batch.load(cfg.out, str(cfg.batch.id)), False
    from hydra.core.override_parser.overrides_parser import OverridesParser

    for o in OverridesParser.create().parse_overrides(args):
        if o.is_sweep_override():
            raise InputError(
                None,
                f"{o.get_key_element()}: a batch (input=<folder | glob>) runs one job per flight and cannot be "
                "swept as well: run one command per value",
            )
    return plan(cfg, label), True


def main() -> None:
    """``fwstab stabilize``: one input as a Hydra run; a batch as a multirun over its flights (one job each,
    through whatever launcher ``hydra/launcher=`` names), then the summary."""
    with cli_errors():
        planned = launch_plan(sys.argv[1:])
    if planned is None:
        _hydra_main()
        return
    batch, run = planned
    install_console()
    code, interrupted = 0, False
    if run and batch.pending:
        argv = sys.argv
        if not any(a in ("-m", "--multirun") for a in argv[1:]):
            argv.insert(1, "--multirun")
        items = ",".join(str(f.index) for f in batch.pending)
        at = _overrides_start(argv)
        argv[at:at] = [f"batch.id={batch.id}", f"batch.item={items}"]
        try:
            _hydra_main()
        except SystemExit as err:  # Hydra's own failure (a job that could not even start): reported above
            code = err.code if isinstance(err.code, int) else 1
            interrupted = code in (130, 143)  # Ctrl-C / SIGTERM, already reported on one line
        except KeyboardInterrupt:
            interrupted = True
    with cli_errors():
        summary = finish_batch(batch, interrupted)
    show_summary(summary)
    if interrupted:
        raise SystemExit(130)
    raise SystemExit(1 if summary.failed or code else 0)

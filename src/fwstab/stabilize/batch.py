"""Many flights in one run: ``input=<folder | glob>`` and ``out=<folder>`` (the library side of the batch mode of
``fwstab stabilize``; the app turns a batch into a Hydra multirun, one job per flight).

**Batch or not** (:func:`batch_kind`): a folder with a ``meta.yaml`` is one clip folder and a file is one video
(both as without a batch); any other folder is a batch, and so is an input with glob characters (``*``, ``?``,
``[``), unless a file or folder of that exact name exists.

**What a batch holds** (:func:`discover`), in name order:

- a dataset root (``dataset.yaml``): its clip folders, as listed there;
- any other folder: the videos and the clip folders directly inside it (not recursive);
- a glob (``recursive`` ``**`` allowed): the videos and clip folders it matches (a clip folder's own video
  stands for its clip folder); any other match (a log, a folder without ``meta.yaml``) is left out.

A video is a file with one of :data:`VIDEO_EXTENSIONS` (any case) that the container probe reads; one the probe
cannot read is a failed flight. Hidden names (``.*``: editors' and macOS' ``._`` files), everything inside the
``out`` folder, and fwstab's own outputs (a ``<stem>.mp4`` or ``<stem>.sbs.mp4`` with a ``<stem>.path.npz``
beside it) are left out.

**A video's log** (:func:`logs_beside`): the files beside it with the same stem (any case) and one of
:data:`LOG_EXTENSIONS` (``flight1.mp4`` + ``flight1.gcsv`` / ``.csv`` / ``.bbl`` / ``.bfl`` / ``.bin`` /
``.log``). None: the video's own motion data (GoPro, Sony, Insta360, DJI, ... read by telemetry-parser); more than
one: the flight fails, naming them (an IMU-free method ignores logs). A clip folder brings its own ``imu.csv``.
``imu=`` is refused in a batch (one log cannot be every flight's); ``lens=`` applies to every video and is refused
when the batch holds clip folders (they carry their own camera); ``orientation=``, ``readout=`` and
``time_offset=`` apply to every flight.

**Outputs**: ``<out>/<name>.mp4`` per flight (``name``: the video's stem or the clip folder's name; names that
collide get their folder's name in front, ``<folder>-<name>``, then ``-2``, ``-3``, ...) with the per-run
derived files beside it (``.path.npz``, ``.path.png``, ``.sbs.mp4``), written atomically by
:func:`~fwstab.stabilize.api.stabilize_source`; an existing output is refused unless ``overwrite``. An ``out``
folder that holds an input of the batch is refused. ``<out>/summary.csv`` and ``<out>/summary.md`` (one row per
flight, :mod:`fwstab.stabilize.summary`) are replaced by each batch run.

**State**: the plan of a batch (:class:`Batch`) is ``<out>/.fwstab-batch/<id>/manifest.json``; every flight,
whichever process or machine runs it, writes its row to ``rows/<index>.json`` there as it ends, so a job that
fails or is killed loses no other flight's row; :meth:`Batch.collect` reads them back (a flight without a row
is failed, or ``interrupted`` after Ctrl-C), and :meth:`Batch.discard` removes the state once the summary is
written.
"""

from __future__ import annotations

import gc
import glob
import json
import logging
import os
import secrets
import shutil
import time
import traceback
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from fwstab.data.cache import clip_dir
from fwstab.data.dataset import Dataset
from fwstab.data.source import NoMotionDataError
from fwstab.errors import FwstabError, InputError
from fwstab.io.atomic import write_text_atomic
from fwstab.io.safety import check_not_inputs, inputs_in_folder
from fwstab.io.video import probe_video
from fwstab.methods.contract import ExternalMethod, Method
from fwstab.stabilize.api import derived_outputs, stabilize_source
from fwstab.stabilize.options import StabilizeOptions
from fwstab.stabilize.summary import BatchSummary, FlightRow, write_summary

log = logging.getLogger(__name__)

#: what a batch takes as a video (compared in lower case); each is also probed
VIDEO_EXTENSIONS = (".mp4", ".mov", ".m4v", ".mkv", ".avi", ".mts", ".m2ts", ".insv", ".360", ".mxf", ".webm")
#: a video's log beside it, ``<stem><extension>`` (compared in lower case)
LOG_EXTENSIONS = (".gcsv", ".csv", ".bbl", ".bfl", ".bin", ".log")
GLOB_CHARS = "*?["
#: the folder under ``out`` holding each batch's plan and finished rows
STATE_DIR = ".fwstab-batch"


def batch_kind(input: str | os.PathLike[str]) -> str | None:
    """``"glob"``, ``"folder"`` (a folder that is not a clip folder), or None (one clip folder or video, or a
    path that does not exist: the single-input rules report it)."""
    s, p = str(input), Path(input)
    if p.exists():
        return "folder" if p.is_dir() and not (p / "meta.yaml").exists() else None
    return "glob" if any(c in s for c in GLOB_CHARS) else None


@dataclass(frozen=True)
class Flight:
    """One flight of a batch: ``input`` as the user's input spells it (the summary's), ``path`` absolute (what
    is read), ``kind`` ``"video"`` or ``"clip"``, the candidate ``logs`` beside a video (absolute), ``out`` the
    absolute output and ``out_shown`` as ``out=`` spells it; ``error``: why it fails before it runs."""

    index: int
    name: str
    kind: str
    input: str
    path: str
    out: str
    out_shown: str
    logs: tuple[str, ...] = ()
    error: str | None = None


def _hidden(p: Path) -> bool:
    return p.name.startswith(".")


def _is_output(p: Path) -> bool:
    """A video fwstab wrote: ``<stem>.mp4`` / ``<stem>.sbs.mp4`` with ``<stem>.path.npz`` beside it."""
    stem = p.stem[: -len(".sbs")] if p.stem.endswith(".sbs") else p.stem
    return (p.parent / f"{stem}.path.npz").exists()


def _inside(p: Path, folder: Path) -> bool:
    a, f = p.resolve(), folder.resolve()
    return a == f or f in a.parents


def glob_root(pattern: str) -> Path:
    """The folder a glob searches: its leading path parts without glob characters."""
    parts = Path(pattern).parts
    fixed = parts[: next((i for i, q in enumerate(parts) if glob.has_magic(q)), len(parts))]
    return Path(*fixed) if fixed else Path(".")


def discover(input: str, out: Path) -> list[tuple[str, Path]]:
    """``(kind, path)`` of every flight of the batch ``input`` (see the module docstring), in name order."""
    kind = batch_kind(input)
    root = Path(input)
    if kind == "folder" and (root / "dataset.yaml").exists():
        ds = Dataset.load(root)
        return [("clip", clip_dir(root, i)) for i in ds.ids()]
    if kind == "folder":
        found = sorted(root.iterdir(), key=lambda p: p.name)
    elif kind == "glob":
        found = sorted((Path(m) for m in glob.glob(input, recursive=True)), key=str)
    else:
        raise InputError(input, "not a batch (a folder without meta.yaml, or a glob)")
    flights: list[tuple[str, Path]] = []
    for p in found:
        if _hidden(p) or _inside(p, out):
            continue
        if p.is_dir():
            if (p / "meta.yaml").is_file():
                flights.append(("clip", p))
        elif p.suffix.lower() in VIDEO_EXTENSIONS and not _is_output(p):
            # a clip folder's own video (a glob such as clips/*/video.mp4) stands for its clip folder
            flights.append(("clip", p.parent) if (p.parent / "meta.yaml").is_file() else ("video", p))
    return list(dict.fromkeys(flights))


def logs_beside(video: Path) -> list[Path]:
    """The logs beside ``video``: same stem (any case), an extension of :data:`LOG_EXTENSIONS`."""
    stem = video.stem.casefold()
    return sorted(
        q
        for q in video.parent.iterdir()
        if q.stem.casefold() == stem and q.suffix.lower() in LOG_EXTENSIONS and q.is_file() and not _hidden(q)
    )


def output_names(found: list[tuple[str, Path]]) -> list[str]:
    """Each flight's output name (a video's stem, a clip folder's name; ``found`` as :func:`discover`'s),
    made unique: names that collide (any case) get their folder's name in front, then ``-2``, ``-3``, ... ."""
    paths = [p for _, p in found]
    base = [p.stem if k == "video" else p.name for k, p in found]
    count: dict[str, int] = {}
    for b in base:
        count[b.casefold()] = count.get(b.casefold(), 0) + 1
    clash = [count[b.casefold()] > 1 and bool(p.parent.name) for p, b in zip(paths, base, strict=True)]
    names = [f"{p.parent.name}-{b}" if c else b for p, b, c in zip(paths, base, clash, strict=True)]
    seen: set[str] = set()
    out = []
    for n in names:
        u, k = n, 1
        while u.casefold() in seen:
            k += 1
            u = f"{n}-{k}"
        seen.add(u.casefold())
        out.append(u)
    return out


def one_line(err: BaseException) -> str:
    """``err`` as one line: an fwstab error as it is, an OSError naming its file, else ``Type: message``."""
    if isinstance(err, FwstabError):
        return str(err)
    if isinstance(err, OSError) and err.filename is not None:
        return f"{err.filename}: {err.strerror or err}"
    return " ".join(f"{type(err).__name__}: {err}".split())


@dataclass
class Batch:
    """A planned batch (see the module docstring): its ``id``, the ``out`` folder (absolute; ``out_shown`` as
    ``out=`` spells it), the user's ``input`` and the flights."""

    id: str
    out: Path
    out_shown: str
    input: str
    flights: list[Flight] = field(default_factory=list)
    method: str = ""

    @property
    def state(self) -> Path:
        return self.out / STATE_DIR / self.id

    @property
    def pending(self) -> list[Flight]:
        """The flights that run (the others failed when planned)."""
        return [f for f in self.flights if f.error is None]

    def save(self) -> None:
        (self.state / "rows").mkdir(parents=True, exist_ok=True)
        data = {"input": self.input, "out_shown": self.out_shown, "method": self.method}
        data["flights"] = [asdict(f) for f in self.flights]
        write_text_atomic(self.state / "manifest.json", json.dumps(data, indent=1))
        for f in self.flights:
            if f.error is not None:
                self.record(f.index, FlightRow(f.input, method=self.method, error=f.error))

    @classmethod
    def load(cls, out: str | os.PathLike[str], id: str) -> Batch:
        out = Path(out).absolute()
        p = out / STATE_DIR / str(id) / "manifest.json"
        try:
            data = json.loads(p.read_text())
        except (OSError, ValueError) as err:
            raise InputError(p, f"the batch's manifest cannot be read ({one_line(err)})") from None
        flights = [Flight(**{**f, "logs": tuple(f["logs"])}) for f in data["flights"]]
        return cls(str(id), out, data["out_shown"], data["input"], flights, str(data.get("method", "")))

    def record(self, index: int, row: FlightRow) -> None:
        write_text_atomic(self.state / "rows" / f"{index}.json", json.dumps(asdict(row)))

    def collect(self, interrupted: bool = False) -> list[FlightRow]:
        """Every flight's row, in the batch's order; a flight without one is failed (its job ended without
        writing it: killed, out of memory or time), or ``interrupted`` when the run was."""
        rows = []
        for f in self.flights:
            p = self.state / "rows" / f"{f.index}.json"
            try:
                rows.append(FlightRow(**json.loads(p.read_text())))
                continue
            except (OSError, ValueError, TypeError):
                pass
            if interrupted:
                rows.append(FlightRow(f.input, method=self.method, status="interrupted"))
            else:
                why = "its job ended without a result (killed? out of memory or time? see the job's log)"
                rows.append(FlightRow(f.input, method=self.method, error=why))
        return rows

    def discard(self) -> None:
        shutil.rmtree(self.state, ignore_errors=True)
        with_state = self.out / STATE_DIR
        if with_state.is_dir() and not any(with_state.iterdir()):
            with_state.rmdir()


def new_batch_id() -> str:
    """A fresh batch id: ``b`` and 8 hex digits, so that ``batch.id=<id>`` on the command line stays a string
    (bare hex digits can read as a number: ``01234567`` as 1234567, ``1234e567`` as inf)."""
    return f"b{secrets.token_hex(4)}"


def plan_batch(input: str, out: str | os.PathLike[str], options: StabilizeOptions, method: str = "") -> Batch:
    """Find the flights of the batch ``input`` and their logs, check the options apply to all of them, create
    the ``out`` folder and save the plan (:meth:`Batch.save`). A flight that cannot run (a file the probe cannot
    read, an existing output without ``overwrite``) is planned as failed; a problem of the batch as a whole
    (nothing found, ``imu=`` given, an ``out`` that is not a folder or holds an input) raises
    :class:`InputError`. ``method``: its name in the rows of flights failed here."""
    out_shown = str(out)
    out = Path(out)
    if options.imu is not None:
        raise InputError(
            None,
            "imu= names one log, but a batch finds each video's log beside it by its stem (flight1.mp4 + "
            "flight1.gcsv / .csv / .bbl / ...): drop imu=",
        )
    if out.suffix.lower() in VIDEO_EXTENSIONS or (out.exists() and not out.is_dir()):
        raise InputError(out, "in a batch out= is a folder (it gets <name>.mp4 per flight and summary.csv / .md)")
    root = Path(input) if batch_kind(input) == "folder" else glob_root(input)
    if _inside(root, out):
        raise InputError(out, f"the output folder holds the batch's input ({input}): choose another out=")
    found = discover(input, out)
    if not found:
        raise InputError(
            input,
            "no videos (" + " ".join(VIDEO_EXTENSIONS) + ") or clip folders (with meta.yaml) found",
        )
    clips = [p for k, p in found if k == "clip"]
    if options.lens is not None and clips:
        raise InputError(
            None,
            f"lens= applies to bare videos, but this batch holds clip folders ({clips[0]}, ...) which carry their "
            "own camera: drop lens=, or run the videos and the clip folders separately",
        )
    logs = {p: logs_beside(p) if k == "video" else [] for k, p in found}
    inputs: list[Path] = [q for ls in logs.values() for q in ls]
    for k, p in found:
        inputs += inputs_in_folder(p) if k == "clip" else [p]
    if options.lens is not None and isinstance(options.lens, str | os.PathLike) and Path(options.lens).exists():
        inputs.append(Path(options.lens))
    check_not_inputs([out], inputs)
    out.mkdir(parents=True, exist_ok=True)
    batch = Batch(new_batch_id(), out.absolute(), out_shown, str(input), method=method)
    for i, ((k, p), name) in enumerate(zip(found, output_names(found), strict=True)):
        target = out / f"{name}.mp4"
        error = None
        if k == "video":
            try:
                probe_video(p)
            except Exception as err:  # any file the probe cannot read is this flight's failure, not the batch's
                error = one_line(err) if isinstance(err, FwstabError) else f"{p}: unreadable video ({one_line(err)})"
        if error is None and target.exists() and not options.overwrite:
            error = str(InputError(target, "output exists (pass overwrite=true to replace it)"))
        shown = str(Path(out_shown) / f"{name}.mp4")
        ls = tuple(str(q.absolute()) for q in logs[p])
        batch.flights.append(Flight(i, name, k, str(p), str(p.absolute()), str(target.absolute()), shown, ls, error))
    batch.save()
    return batch


def _uses_imu(method: Method | ExternalMethod) -> bool:
    return isinstance(method, Method) and bool(method.uses_imu)


def stabilize_flight(
    flight: Flight, method: Method | ExternalMethod, options: StabilizeOptions, label: str | None = None
) -> FlightRow:
    """Stabilize one flight of a batch into its output and return its summary row (``label``: the method's name
    there; default its class's); any failure becomes a failed row with its one-line error (the traceback of an
    unexpected exception is logged at DEBUG level)."""
    name = label or getattr(method, "name", type(method).__name__)
    row = FlightRow(flight.input, method=name)
    if flight.error is not None:
        row.error = flight.error
        return row
    t0 = time.perf_counter()
    imu = None
    if flight.kind == "video" and _uses_imu(method):
        if len(flight.logs) > 1:
            names = ", ".join(Path(q).name for q in flight.logs)
            row.error = f"{flight.input}: several logs beside it ({names}): keep one, or rename the others"
            return row
        imu = flight.logs[0] if flight.logs else None
        row.log = str(Path(flight.input).parent / Path(imu).name) if imu else "(the video's own)"
    elif flight.kind == "clip":
        row.log = "(clip folder)" if _uses_imu(method) else ""
    opts = replace(options, imu=imu, lens=options.lens if flight.kind == "video" else None)
    targets = flight_outputs(Path(flight.out), opts)
    before = {p for p in targets if p.exists()}
    gc.freeze()  # as a one-shot run: what lives now is not walked by the transcode's collections
    done = False
    try:
        res = stabilize_source(flight.path, method, flight.out, opts)
        done = True
    except NoMotionDataError as err:
        stem = Path(flight.input).stem
        looked = " / ".join([f"{stem}{LOG_EXTENSIONS[0]}", *LOG_EXTENSIONS[1:]])
        problem = f"no log beside it ({looked}) and the video carries no motion data telemetry-parser reads"
        row.log, row.error = "", str(InputError(flight.input, f"{problem} ({err.reason})"))
    except Exception as err:  # one bad flight must not stop the others: its error goes into its row
        row.error = one_line(err)
        if not isinstance(err, FwstabError | OSError):
            log.debug("%s: %s", flight.input, traceback.format_exc())
    else:
        row.status, row.output, row.frames = "ok", flight.out_shown, int(res.stats.frames)
        if res.zoom is not None and len(res.zoom):
            row.zoom_mean, row.zoom_max = float(res.zoom.mean()), float(res.zoom.max())
        if res.time_offset is not None:
            row.sync_offset_ms = float(res.time_offset) * 1e3
        row.sync_confidence = None if res.sync_confidence is None else float(res.sync_confidence)
        row.notes = len(res.notes)
    finally:
        gc.unfreeze()
        if not done:  # failed or interrupted: none of the flight's outputs stays (each was written atomically)
            for p in targets:
                if p not in before:
                    p.unlink(missing_ok=True)
    row.seconds = time.perf_counter() - t0
    return row


def flight_outputs(out: Path, options: StabilizeOptions) -> list[Path]:
    """Every file a run writes for the output ``out``: the video, ``.path.npz``, and as asked ``.sbs<suffix>``
    and ``.path.png`` (:func:`~fwstab.stabilize.api.derived_outputs`)."""
    sbs, png = derived_outputs(out, options.side_by_side, options.path_plot)
    return [p for p in (out, sbs, png, out.with_name(f"{out.stem}.path.npz")) if p is not None]


def finish_batch(batch: Batch, interrupted: bool = False) -> BatchSummary:
    """Collect the rows (:meth:`Batch.collect`), write the summary files, remove the batch's state."""
    rows = batch.collect(interrupted)
    csv_path, md_path = write_summary(batch.out, rows)
    batch.discard()
    return BatchSummary(rows, csv_path, md_path)

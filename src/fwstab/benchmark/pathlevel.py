"""Path-level ground truth, shared by ``fwstab benchmark paths | oracle | bands | floor``: no video is rendered.

**Clips** (:func:`select_clips`): ``clips=[<clip folder>, ...]``, else the ``split`` of the dataset ``data``
(``split=all``: every clip). Each must be synthetic (``gt/``: the true and the intended camera).
``max_input_jitter`` (deg/s) keeps the clips whose input jitter (:func:`input_jitter`: the unstabilized camera's
residual rate against the intended path at the frames' mid-row times) is below it.

**Sync** (:func:`clip_source`, :func:`plan_clip`): ``prepared`` takes the IMU time offset exactly as
``fwstab stabilize sync=auto`` does (:func:`fwstab.stabilize.api.synced_source`: the prepare cache's estimate,
else the method's own preparation, else a flow estimate); ``truth`` puts the IMU on the synthetic clip's true
clock (:func:`clip_source`: the fault truth's time map where the clock drifts or steps, else the true offset),
so what is left is the gyro's own noise, bias and faults, and the method.

**Plans** (:func:`plan_clip`): as ``fwstab stabilize`` plans them (:func:`fwstab.stabilize.api.plan_with_zoom`):
the method's plan levelled by ``horizon_lock`` / ``pitch_lock``, the zoom guard, the shared zoom (``warp.zoom``)
with the zoom limit's re-plans, at the input's size. Methods come from ``conf/method`` (:func:`spec_method`).

**Scores** (:func:`plan_scores`): :func:`fwstab.metrics.evaluate.ground_truth_metrics` on the plan's real and
virtual paths (the effective virtual camera in the ground-truth world, so world-frame offsets, sync error and
gyro drift count): ``attenuation_db``, ``jitter_deg_s`` (deg/s), ``input_jitter_deg_s``, ``deviation_deg`` (RMS
from the intended path); the zoom's ``crop`` (mean ``1 / zoom``), ``zoom_max``, ``need_max`` (the largest
per-frame need, at most ``max_zoom``), ``over`` (frames still over ``max_zoom``), ``replans``, ``lowered``,
``guarded``; ``horizon_deg``, the RMS roll of the output camera against the synthetic world's level horizon.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from fwstab.data.clip import Clip
from fwstab.data.dataset import Dataset
from fwstab.data.source import Source, load_source
from fwstab.errors import InputError
from fwstab.geometry.rolling_shutter import mid_row_time
from fwstab.geometry.rotations import qconj, qexp, qlog, qmul
from fwstab.imu.clock import ClockModel, to_video_clock
from fwstab.io.atomic import write_text_atomic
from fwstab.methods import ExternalMethod, Method, PlanContext, SmootherMethod, build_method
from fwstab.methods.contract import RealPath
from fwstab.metrics.ground_truth import effective_virtual, horizon_roll_deg, jitter_deg_s
from fwstab.smoothing.base import Smoother
from fwstab.stabilize.api import output_size, plan_context, plan_with_zoom, synced_source
from fwstab.stabilize.options import StabilizeOptions, options_from_config
from fwstab.stabilize.zoom_limit import ZoomFit

log = logging.getLogger(__name__)

SYNC_MODES = ("prepared", "truth")
#: ``<method>:<value>[:<value>]``: the ``conf/method`` options a spec's values set, in order
SPEC_OPTIONS: dict[str, tuple[str, ...]] = {
    "plain3d": ("time_constant",),
    "lowpass": ("cutoff_hz", "order"),
    "causal": ("time_constant", "lookahead"),
    "gyroflow_default": ("smoothness",),
    "optimal": ("max_zoom",),
}
#: the diagnostic low-pass with its ends pinned to the real camera (:class:`PinnedLowPass`)
PINNED = "lowpass-pinned"
#: a path spec's prefix: that method planned on the true camera path (:class:`OnTruePath`)
TRUTH = "truth:"


# ------------------------------------------------------------------------------------------------- clips
def select_clips(cfg: DictConfig) -> list[Clip]:
    """The clips ``cfg.clips`` names, else ``cfg.split`` of the dataset ``cfg.data``; each must have ground truth."""
    if cfg.clips:
        items = [cfg.clips] if isinstance(cfg.clips, str) else list(cfg.clips)
        clips = [Clip.load(str(c)) for c in items]
        names = [c.id for c in clips]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InputError(None, f"clips=[...] names several clip folders {', '.join(dup)} (results are per name)")
    elif cfg.data:
        ds = Dataset.load(str(cfg.data))
        split = None if cfg.split in (None, "all") else str(cfg.split)
        clips = ds.clips(split)
        if not clips:
            raise InputError(ds.root / "dataset.yaml", f"no clips in split {cfg.split!r}")
    else:
        raise InputError(None, "give data=<dataset root> (with split=) or clips=[<clip folder>, ...]")
    for c in clips:
        if not c.has_gt:
            raise InputError(c.dir / "gt", "no ground truth: the path-level benchmarks score synthetic clips")
    return clips


def mid_row_times(clip: Clip) -> np.ndarray:
    """``(N,)`` s, the frames' middle-row read-out times on the video clock."""
    return mid_row_time(clip.frame_times().t_start, clip.camera.height, clip.meta.readout)


def truth_at(clip: Clip, t: np.ndarray) -> tuple[torch.Tensor, torch.Tensor, float]:
    """``(q_true, q_intended, fps)`` of the synthetic ``clip`` at the times ``t`` (float64 tensors)."""
    gt = clip.gt()
    q_true = torch.as_tensor(gt.true_track().at(t, extrapolate=True))
    q_int = torch.as_tensor(gt.intended_track().at(t, extrapolate=True))
    return q_true, q_int, 1.0 / float(np.median(np.diff(t)))


def input_jitter(clip: Clip) -> float:
    """The unstabilized camera's residual jitter (deg/s) against the intended path at the mid-row times."""
    q_true, q_int, fps = truth_at(clip, mid_row_times(clip))
    return float(jitter_deg_s(q_true, q_int, fps))


def calm_clips(clips: Sequence[Clip], max_input_jitter: float | None) -> tuple[list[Clip], dict[str, float]]:
    """``(kept, skipped {id: input jitter})``: the clips below ``max_input_jitter`` deg/s (None: all kept)."""
    if max_input_jitter is None:
        return list(clips), {}
    kept, skipped = [], {}
    for c in clips:
        j = input_jitter(c)
        if j < float(max_input_jitter):
            kept.append(c)
        else:
            skipped[c.id] = j
    if not kept:
        raise InputError(None, f"no clip has an input jitter below max_input_jitter={max_input_jitter} deg/s")
    return kept, skipped


# ------------------------------------------------------------------------------------------------ methods
class PinnedLowPass(Smoother):
    """A diagnostic, not a shipped method: scipy's zero-phase Butterworth (``filtfilt``, order ``order``, cutoff
    ``cutoff_hz``) of the path's rotation vectors relative to the clip's middle frame. ``filtfilt``'s odd
    padding pins the first and last frames to the real camera (what :mod:`fwstab.smoothing.lowpass`'s end
    extension avoids)."""

    def __init__(self, cutoff_hz: float = 0.75, order: int = 2) -> None:
        if not float(cutoff_hz) > 0 or not 1 <= int(order) <= 8:
            raise InputError(None, f"{PINNED}:<Hz>[:<order>] needs Hz > 0 and order 1..8, got {cutoff_hz}, {order}")
        self.cutoff_hz, self.order = float(cutoff_hz), int(order)

    def smooth(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray:
        from scipy.signal import butter, filtfilt

        q = np.asarray(q_real, dtype=np.float64)
        ref = q[len(q) // 2]
        rv = qlog(qmul(qconj(ref)[None], q))
        fs = 1.0 / float(np.median(np.diff(t)))
        if not self.cutoff_hz < fs / 2:
            raise InputError(None, f"{PINNED}: cutoff {self.cutoff_hz:g} Hz is not below half of {fs:g} fps")
        b, a = butter(self.order, self.cutoff_hz / (fs / 2))
        out = filtfilt(b, a, rv, axis=0, padtype="odd", padlen=min(len(rv) - 1, 180))
        return qmul(ref[None], qexp(out))


class PostLevelled(Method):
    """``method`` with the horizon / pitch lock as the post-step (:func:`fwstab.methods.horizon.lock_horizon`),
    also for a method that levels its own path (``optimal``: inside its crop budget)."""

    def __init__(self, method: Method) -> None:
        self.inner = method
        self.uses_imu, self.limits_smoothing = method.uses_imu, method.limits_smoothing
        self.prepares_clip = method.prepares_clip

    @property
    def name(self) -> str:
        return self.inner.name

    def plan(self, ctx: PlanContext):
        return self.inner.plan(replace(ctx, horizon_lock=0.0, pitch_lock=0.0))

    def prepared_sync(self, source, progress=None, window_s=10.0, max_pairs=300):
        return self.inner.prepared_sync(source, progress, window_s, max_pairs)

    def prepared_pairs(self, source, pairs, step, cam, bands=1, progress=None):
        return self.inner.prepared_pairs(source, pairs, step, cam, bands, progress)


@dataclass(frozen=True)
class TrueContext(PlanContext):
    """A plan context whose real path is the synthetic clip's *true* camera (``gt/trajectory.npz``) at the
    frames' rows: what a perfect gyro, sync and repair would give."""

    def real_path(self) -> RealPath:
        src = self.source
        a, b = self.frames
        H, ro = src.camera.height, src.readout
        track = src.clip.gt().true_track()
        t_mid = mid_row_time(src.t_start[a:b], H, ro)
        rows = track.per_frame_rows(src.t_start[a:b], H, ro, self.rows, extrapolate=True)
        return RealPath(t_mid, track.at(t_mid, extrapolate=True), rows)


class OnTruePath(Method):
    """A diagnostic row (path spec ``truth:<spec>``): ``method`` planned on the true camera path
    (:class:`TrueContext`), the bound of a perfect repair: the warp's real camera is then exact, so the output
    shakes by the smoother's residual alone. Only for methods that read their path from the context (the
    classical smoothers, not the model: its windows integrate the log)."""

    def __init__(self, method: Method) -> None:
        if method.prepares_clip:
            raise InputError(None, f"methods: truth:<spec> plans a classical path, not {method.name}")
        self.inner = method
        self.uses_imu, self.limits_smoothing = method.uses_imu, method.limits_smoothing
        self.levels_itself = method.levels_itself

    @property
    def name(self) -> str:
        return f"truth:{self.inner.name}"

    def plan(self, ctx: PlanContext):
        if not ctx.source.clip.has_gt:
            raise InputError(ctx.source.clip.dir / "gt", "truth:<spec> needs a synthetic clip's ground truth")
        fields = {f: getattr(ctx, f) for f in PlanContext.__dataclass_fields__}
        return self.inner.plan(TrueContext(**fields))


def conf_method(overrides: Sequence[str], what: str) -> Method:
    """The in-house method ``fwstab stabilize`` builds for the overrides (``method=<name>``, ``method.<key>=...``)."""
    from fwstab.apps.hydra_app import compose_config

    try:
        node = compose_config("stabilize", list(overrides)).method
    except Exception as err:  # hydra raises several types; any of them is a config error here
        msg = " ".join(str(err).split()).split(" Config search path")[0]
        raise InputError(None, f"{what}: {msg}") from None
    method = build_method(node)
    if isinstance(method, ExternalMethod):
        raise InputError(None, f"{what}: {method.name} renders its own video and has no camera path to score")
    return method


def spec_method(spec: str) -> Method:
    """The method of a path spec: a ``conf/method`` name, ``<name>:<value>[:<value>]`` (:data:`SPEC_OPTIONS`:
    ``plain3d:<τ s>``, ``lowpass:<Hz>[:<order>]``, ``causal:<τ s>:<lookahead frames>``, ...),
    ``lowpass-pinned:<Hz>[:<order>]`` (:class:`PinnedLowPass`), or ``truth:<spec>`` (:class:`OnTruePath`)."""
    if str(spec).startswith(TRUTH):
        return OnTruePath(spec_method(str(spec)[len(TRUTH) :]))
    name, *values = str(spec).split(":")
    if name == PINNED:
        if len(values) > 2:
            raise InputError(None, f"methods: {spec!r}: use {PINNED}:<Hz>[:<order>]")
        try:
            hz = float(values[0]) if values else 0.75
            return SmootherMethod(PinnedLowPass(hz, int(values[1]) if len(values) > 1 else 2))
        except ValueError:
            raise InputError(None, f"methods: {spec!r}: use {PINNED}:<Hz>[:<order>] (numbers)") from None
    keys = SPEC_OPTIONS.get(name, ())
    if len(values) > len(keys):
        form = ":".join([name, *(f"<{k}>" for k in keys)]) if keys else name
        raise InputError(None, f"methods: {spec!r}: too many values (the form is {form})")
    sets = [f"method.{k}={v}" for k, v in zip(keys, values, strict=False)]
    return conf_method([f"method={name}", *sets], f"methods: {spec!r}")


def checkpoint_method(name: str, ckpt: Any, overrides: Sequence[str] = ()) -> Method:
    """``method=model`` with the checkpoint ``ckpt`` and the ``method.*`` ``overrides`` (else its defaults: the
    zoom guard on)."""
    if not Path(str(ckpt)).is_file():
        raise InputError(ckpt, f"checkpoint for {name!r} not found")
    for o in overrides:
        if not str(o).startswith("method."):
            raise InputError(None, f"checkpoint_overrides: {o!r} is not a method.<key>=<value> override")
    return conf_method(["method=model", f"method.checkpoint={ckpt}", *map(str, overrides)], f"checkpoints.{name}")


# ------------------------------------------------------------------------------------------------- planning
def path_options(cfg: DictConfig) -> StabilizeOptions:
    """The stabilize options of the plans from ``cfg``'s ``horizon_lock``, ``pitch_lock``, ``allow_partial`` and
    ``warp`` (``rows``, ``lens_correction``, ``zoom``) and the ``sync`` mode."""
    if cfg.sync not in SYNC_MODES:
        raise InputError(None, f"sync must be {' or '.join(SYNC_MODES)}, got {cfg.sync!r}")
    keys = ("horizon_lock", "pitch_lock", "allow_partial", "warp")
    node = OmegaConf.create({k: cfg[k] for k in keys if k in cfg})
    opts = options_from_config(node)
    return replace(opts, sync="auto" if cfg.sync == "prepared" else "meta", path_plot=False)


def true_clock(clip: Clip) -> ClockModel:
    """The synthetic clip's true IMU clock: its fault truth's time map (``gt/faults.npz``: drift and steps) as a
    :class:`~fwstab.imu.clock.ClockModel`, else the constant offset of ``gt/trajectory.npz``."""
    from fwstab.synth.faults import read_fault_truth

    truth = read_fault_truth(clip.dir)
    if truth is None:
        return ClockModel.constant(float(clip.gt().time_offset))
    tm = truth.time_map  # t_video = (1 + d) t + offset + sum of the steps passed: segment j's offset at t_ref 0
    offsets = float(tm.offset) + np.concatenate([[0.0], np.cumsum(tm.step_size)])
    return ClockModel(tuple(offsets.tolist()), float(tm.drift), tuple(tm.step_t_imu), 0.0)


def clip_source(clip: Clip, sync: str) -> Source:
    """The clip as ``fwstab stabilize`` loads it; with ``sync="truth"`` on the true IMU clock
    (:func:`true_clock`): a constant offset as ``time_offset``, a drifting or stepped clock as the synced
    Source of a whole-flight sync carries it (the IMU mapped onto the video clock, ``time_offset`` 0, the clip's
    ``meta.clock``), so every IMU method, a model's preparation included, reads the log on the true clock."""
    if sync != "truth":
        return load_source(clip.dir)
    clock = true_clock(clip)
    if clock.is_constant:
        return load_source(clip.dir, time_offset=clock.offsets[0])
    src = load_source(clip.dir, time_offset=0.0)
    imu = to_video_clock(src.imu, clock)
    meta = replace(src.clip.meta, time_offset=0.0, clock=clock)
    return replace(src, clip=src.clip.with_imu(imu, meta), imu=imu, time_offset=0.0)


@dataclass(frozen=True)
class Planned:
    """A planned clip: the plan's context (the synced source, the frames) and the zoom fit (``fit.plan``)."""

    ctx: PlanContext
    fit: ZoomFit


def plan_clip(
    src: Source, method: Method, opts: StabilizeOptions, notes: list[str] | None = None, memo: dict | None = None
) -> Planned:
    """``method``'s plan of ``src`` as ``fwstab stabilize`` makes it (module docstring). ``memo``: a dict shared by
    the rows of one clip, keeping the synced source of the IMU methods that prepare nothing themselves (their
    sync is the same: one flow estimate per clip where nothing is cached)."""
    notes = [] if notes is None else notes
    key = "shared sync" if method.uses_imu and not method.prepares_clip else None
    if memo is not None and key in memo:
        synced, frames = memo[key]
    else:
        synced, frames = synced_source(src, method, opts, notes)
        if memo is not None and key is not None:
            memo[key] = (synced, frames)
    ctx = plan_context(synced, frames, opts)
    return Planned(ctx, plan_with_zoom(method, ctx, output_size(synced, opts.output_size), opts))


@contextmanager
def quiet(*names: str) -> Iterator[None]:
    """The loggers ``names`` at WARNING for the block (the sync's per-run information lines)."""
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.WARNING)
    try:
        yield
    finally:
        for lg, lv in zip(loggers, levels, strict=True):
            lg.setLevel(lv)


# ------------------------------------------------------------------------------------------------- scores
def effective_path(clip: Clip, t: np.ndarray, q_real: np.ndarray, q_virtual: np.ndarray):
    """``(q_eff, q_intended, fps)``: what a warp from ``q_real`` to ``q_virtual`` shows, in the ground-truth world
    (:func:`fwstab.metrics.ground_truth.effective_virtual`), and the intended path at ``t``."""
    q_true, q_int, fps = truth_at(clip, t)
    qr = torch.as_tensor(np.asarray(q_real, dtype=np.float64))
    qv = torch.as_tensor(np.asarray(q_virtual, dtype=np.float64))
    qr, qv = qr / qr.norm(dim=-1, keepdim=True), qv / qv.norm(dim=-1, keepdim=True)
    return effective_virtual(q_true, qr, qv), q_int, fps


GT_KEYS = ("attenuation_db", "jitter_deg_s", "input_jitter_deg_s", "deviation_deg")


def plan_scores(clip: Clip, planned: Planned) -> dict[str, float]:
    """The scores of the module docstring for one planned clip."""
    from fwstab.metrics.evaluate import ground_truth_metrics

    fit, (a, b) = planned.fit, planned.ctx.frames
    plan = fit.plan
    path = {"t": plan.t, "q_virtual": plan.plot_virtual, "q_real": plan.plot_real, "frames": np.arange(a, b)}
    g = ground_truth_metrics(clip, path)
    q_eff, _, _ = effective_path(clip, plan.t, plan.plot_real, plan.plot_virtual)
    zoom = np.asarray(fit.zoom, dtype=np.float64)
    return {
        **{k: float(g[k]) for k in GT_KEYS},
        "crop": float(np.mean(1.0 / zoom)),
        "zoom_max": float(zoom.max()),
        "need_max": float(np.max(fit.required)) if fit.required is not None else float(zoom.max()),
        "over": int(np.count_nonzero(fit.infeasible)),
        "replans": int(fit.replans),
        "lowered": int(fit.lowered),
        "guarded": int(fit.guarded),
        "horizon_deg": float(horizon_roll_deg(q_eff).pow(2).mean().sqrt()),
        "frames": int(b - a),
    }


def mean_of(rows: Iterable[dict[str, Any]]) -> dict[str, float]:
    """The mean of every numeric score over the rows without an ``error`` (the clips a path ran on)."""
    ok = [r for r in rows if "error" not in r]
    keys = [k for k, v in (ok[0].items() if ok else ()) if isinstance(v, int | float) and not isinstance(v, bool)]
    return {k: float(np.mean([r[k] for r in ok])) for k in keys}


# ------------------------------------------------------------------------------------------------- output
def write_results(cfg: DictConfig, name: str, result: dict[str, Any]) -> Path | None:
    """``result`` as JSON to ``cfg.out``, else to ``<name>.json`` in the Hydra run's output folder (none outside
    a Hydra run); returns the file written."""
    out = cfg.get("out")
    if not out:
        from hydra.core.hydra_config import HydraConfig

        if not HydraConfig.initialized():
            return None
        out = Path(HydraConfig.get().runtime.output_dir) / f"{name}.json"
    out = Path(str(out))
    if out.is_dir():
        raise InputError(out, "out= is a folder: give a file name")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, json.dumps(result, indent=1) + "\n")
    log.info(f"wrote {out}")
    return out


def print_table(title: str, header: Sequence[str], rows: Iterable[Sequence[Any]], digits: int = 2) -> None:
    """A rich table on stdout (numbers to ``digits`` places, integers as they are)."""
    from rich.console import Console
    from rich.table import Table

    t = Table(title=title)
    for i, h in enumerate(header):
        t.add_column(str(h), justify="left" if i == 0 else "right")
    for r in rows:
        t.add_row(*(_cell(v, digits) for v in r))
    Console(width=200).print(t)


def _cell(v: Any, digits: int) -> str:
    if isinstance(v, bool) or v is None:
        return "" if v is None else str(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.{digits}f}" if np.isfinite(v) else str(v)
    return str(v)

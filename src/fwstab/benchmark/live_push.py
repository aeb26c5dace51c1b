"""``fwstab benchmark live-push``: the live model's own per-frame cost (:class:`~fwstab.live.model.ModelPath`),
apart from the loop's decoder, warps and encoder.

One replay of ``clip`` through ``fwstab live method=model`` (not paced, ``path=plain``) records each frame's
:meth:`~fwstab.live.model.ModelPath.see` / ``push`` arguments and the track's answers; the calls are then
replayed ``repeats`` times on fresh paths of each variant, interleaved (the same machine state), timing every
``push``. Variants, each adding one change to the one before:

- ``rerun``: every window's head inputs recomputed each frame (the per-window reference
  :meth:`~fwstab.live.model.ModelPath._window_at`), the prior and bank streams each on its own, the pair's flow
  and encoders in the calling thread;
- ``kept``: the windows' rows kept (:mod:`fwstab.live.model_rows`);
- ``together``: the streams stepped together (:func:`~fwstab.smoothing.causal.push_many`);
- ``worker``: the flow and encoders in a worker thread beside the frame's other work (the default path).

Printed per variant: ``push`` median and p99 (ms, the first ``skip`` frames left out), the calling thread's CPU
time per push (median: on a loaded machine the wall-clock figures move with the load, this much less; with the
worker it leaves out the worker's share), the process's CPU time per frame (all threads; the lowest of the
repeats), and the largest angle between its path and the first variant's (deg).
"""

from __future__ import annotations

import os
import resource
import tempfile
import time
from contextlib import contextmanager
from typing import Any

import numpy as np
from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.benchmark.pathlevel import print_table


class _Recorded:
    """The live track's answers of one replay, by question (each asked again in the same order)."""

    def __init__(self, track: Any = None, store: dict | None = None) -> None:
        self.track, self.store = track, {} if store is None else store

    def _ask(self, name: str, times: Any, offset: float) -> np.ndarray:
        key = (name, np.asarray(times).tobytes(), float(offset))
        if self.track is not None:
            self.store[key] = getattr(self.track, name)(times, offset).copy()
        return self.store[key].copy()

    def at(self, times: Any, offset: float) -> np.ndarray:
        return self._ask("at", times, offset)

    def samples(self, times: Any, offset: float) -> np.ndarray:
        return self._ask("samples", times, offset)


def record(clip: str, model: Any, lookahead: int) -> tuple[list[tuple], dict]:
    """One replay's ``(frame, t_start, offset, t, q, q_rows)`` per frame and the track's answers."""
    from fwstab.live import model as lm
    from fwstab.live.feed import replay_feed
    from fwstab.live.run import LiveOptions, run_live

    calls: list[list] = []
    store: dict = {}
    see, push = lm.ModelPath.see, lm.ModelPath.push

    def see_rec(self, frame, t_start, track, offset):
        calls.append([frame, t_start, offset])
        return see(self, frame, t_start, _Recorded(track, store), offset)

    def push_rec(self, t, q, rows):
        calls[-1] += [t, np.array(q), np.array(rows)]
        return push(self, t, q, rows)

    lm.ModelPath.see, lm.ModelPath.push = see_rec, push_rec
    try:
        with tempfile.TemporaryDirectory() as tmp:
            opts = LiveOptions(path="plain", status=False, overwrite=True, model_lookahead=lookahead)
            run_live(replay_feed(clip, None), None, f"{tmp}/o.mp4", opts, model=model)
    finally:
        lm.ModelPath.see, lm.ModelPath.push = see, push
    return [tuple(c) for c in calls if len(c) == 6], store


@contextmanager
def _streams_apart(on: bool):
    """The streams each on its own (``on``) for the paths made inside."""
    from fwstab.live import model as lm

    saved = lm.push_many, lm.peek_many
    if on:
        lm.push_many = lambda streams, t, q: [s.push(t, q) for s in streams]
        lm.peek_many = lambda streams: [s.peek() for s in streams]
    try:
        yield
    finally:
        lm.push_many, lm.peek_many = saved


def replay(calls: list[tuple], store: dict, model: Any, camera: Any, readout: float, variant: str, L: int) -> tuple:
    """``(push seconds per frame, the calling thread's CPU seconds per push, the process's CPU seconds per
    frame, path)`` of one replay of the recorded calls."""
    from fwstab.live.model import ModelPath

    order = ["rerun", "kept", "together", "worker"]
    level = order.index(variant)
    with _streams_apart(level < 2):
        path = ModelPath(model.net, model.cfg, camera, readout, L, None, clamp=False, worker=level >= 3)
        if level < 1:
            path._steps = None
        track, out, dt, th = _Recorded(None, store), [], [], []
        c0 = resource.getrusage(resource.RUSAGE_SELF)
        for frame, t_start, offset, t, q, rows in calls:
            path.see(frame, t_start, track, offset)
            a, b = time.perf_counter(), time.thread_time()
            out += path.push(t, q, rows)
            dt.append(time.perf_counter() - a)
            th.append(time.thread_time() - b)
        c1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime) / len(calls)
    return np.asarray(dt), np.asarray(th), cpu, np.asarray(out)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = a / np.linalg.norm(a, axis=1, keepdims=True), b / np.linalg.norm(b, axis=1, keepdims=True)
    b = np.where(np.einsum("ij,ij->i", a, b)[:, None] < 0, -b, b)
    return np.degrees(2 * np.arctan2(np.linalg.norm(a - b, axis=1), np.linalg.norm(a + b, axis=1)))


def benchmark_live_push(cfg: DictConfig) -> list[dict[str, Any]]:
    import torch

    from fwstab.benchmark.live import live_model
    from fwstab.data.source import load_source

    model = live_model(cfg)
    L, skip = int(cfg.lookahead), int(cfg.skip)
    calls, store = record(str(cfg.clip), model, L)
    torch.set_num_threads(1)
    src = load_source(str(cfg.clip))
    load0 = os.getloadavg()[0]
    best: dict[str, dict[str, Any]] = {}
    paths: dict[str, np.ndarray] = {}
    for _ in range(int(cfg.repeats)):
        for v in cfg.variants:
            dt, th, cpu, out = replay(calls, store, model, src.camera, float(src.readout), str(v), L)
            row = {"variant": str(v), "median_ms": float(np.median(dt[skip:]) * 1e3)}
            row["thread_ms"] = float(np.median(th[skip:]) * 1e3)
            row |= {"p99_ms": float(np.percentile(dt[skip:], 99) * 1e3), "cpu_ms": cpu * 1e3}
            if v not in best or row["cpu_ms"] < best[v]["cpu_ms"]:
                best[v] = row
            paths[str(v)] = out
    first = paths[str(cfg.variants[0])]
    rows = [best[str(v)] | {"vs_first_deg": float(_angle_deg(paths[str(v)], first).max())} for v in cfg.variants]
    load = (load0 + os.getloadavg()[0]) / 2
    print_table(
        f"live method=model, ModelPath alone: {len(calls)} frames of {cfg.clip}, L={L} (load {load:.1f})",
        ["variant", "push median ms", "push p99 ms", "thread CPU ms", "CPU ms/frame", f"vs {cfg.variants[0]} (deg)"],
        [
            [r["variant"], r["median_ms"], r["p99_ms"], r["thread_ms"], r["cpu_ms"], f"{r['vs_first_deg']:.1e}"]
            for r in rows
        ],
        digits=2,
    )
    return rows


main = hydra_app("benchmark_live_push")(benchmark_live_push)

if __name__ == "__main__":
    main()

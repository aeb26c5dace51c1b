"""``fwstab benchmark throughput``: stabilize throughput vs a plain decode + encode, and peak memory.

``process=true`` first times whole ``fwstab stabilize`` processes against the ``ffmpeg`` CLI
(:mod:`fwstab.benchmark.process`: offset known, ``sync=auto``, ``method=model``); the loop table below follows
(``loop=false`` skips it).

On a 1080p60 clip (``clip=<clip folder>``, or a synthetic one rendered with the ``synth/video=hd`` settings
into ``cache_dir``, ``synth.video.duration_s`` long, reused on later runs) it measures in the same run:

- **baseline**: a plain PyAV decode -> encode loop of the clip (FFmpeg's threaded decoder, libx264 with the
  same ``preset`` and ``crf``, yuv420p, the input's time base), the way the SPEC 11 figure was taken;
- **stabilize**: the ``method`` path of ``fwstab stabilize`` (default ``gyroflow_default``, adaptive
  zoom, same encoder settings), reported as the pipeline's frames per second (decode + warp + encode) and
  end to end (plus the gyro-video sync, camera path, zoom and map set-up, without the interpreter start-up);
  one job per entry of ``kernels`` (``warp.kernel``: ``auto`` / ``native`` / ``opencv``, default ``[auto]``),
  so the native kernel and dense maps + ``cv2.remap`` can be compared in the same run.

Besides wall-clock fps, each job's CPU time per frame (all threads) is reported: on a machine shared with
other work the wall-clock ratio moves with the load (alternate with ``repeats``), the CPU cost does not.

Each job runs in its own subprocess (``isolate=true``) so its peak resident memory (``VmHWM``) is its own;
``repeats`` alternates the two jobs and reports the medians (the machine may be shared). Targets:
stabilize fps >= 0.75x the baseline's, peak memory <= 1.5 GB on a 20 s 1080p60 clip.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import av
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import hydra_app
from fwstab.config import to_dataclass
from fwstab.errors import InputError

_MARK = "BENCH_RESULT "


def _max_rss_mb() -> float:
    """This process's peak resident memory (MB): ``VmHWM`` of ``/proc/self/status`` (per address space, so
    a fresh subprocess does not inherit its parent's peak as ``ru_maxrss`` can), else ``ru_maxrss``."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0  # kB
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


def synthetic_clip(cfg: DictConfig) -> Path:
    """The cached synthetic clip for ``cfg.synth`` (rendered once)."""
    from fwstab.synth.flight import FlightConfig
    from fwstab.synth.foreground import ForegroundConfig
    from fwstab.synth.generate import ClipSpec, VideoConfig, generate_clip
    from fwstab.synth.imu import ImuSynthConfig
    from fwstab.utils.progress import progress_bar

    s = cfg.synth
    video = to_dataclass(VideoConfig, s.video, "synth.video")
    d = Path(cfg.cache_dir) / (
        f"{cfg.category}-{video.width}x{video.height}-{video.fps:g}fps-{video.duration_s:g}s-seed{cfg.seed}"
    )
    if (d / "meta.yaml").exists():
        return d
    spec = ClipSpec(
        str(cfg.category),
        int(cfg.seed),
        video,
        to_dataclass(FlightConfig, s.flight, "synth.flight"),
        to_dataclass(ImuSynthConfig, s.imu, "synth.imu"),
        to_dataclass(ForegroundConfig, s.foreground, "synth.foreground"),
    )
    n = int(round(video.duration_s * video.fps))
    print(f"rendering the benchmark clip {d} ({n} frames, once)", flush=True)
    with progress_bar(f"rendering {d.name}", n) as adv:
        generate_clip(d, spec, instantiate(s.camera), instantiate(s.scene), overwrite=False, progress=adv)
    return d


def plain_transcode(src: Path, dst: Path, preset: str, crf: int, codec: str = "libx264") -> dict[str, Any]:
    """The baseline: decode -> encode, frame by frame, one Python loop."""
    t0, c0 = time.perf_counter(), time.process_time()
    n = 0
    with av.open(str(src)) as ic, av.open(str(dst), "w") as oc:
        s = ic.streams.video[0]
        s.thread_type = "AUTO"
        o = oc.add_stream(codec, rate=s.average_rate)
        o.width, o.height, o.pix_fmt = s.codec_context.width, s.codec_context.height, "yuv420p"
        o.codec_context.time_base = s.time_base
        o.codec_context.thread_type = "AUTO"  # frame threads, as the stabilize pipeline and the ffmpeg CLI
        o.options = {"crf": str(crf), "preset": preset}
        for frame in ic.decode(s):
            oc.mux(o.encode(frame))
            n += 1
        oc.mux(o.encode(None))
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"frames": n, "seconds": dt, "fps": n / dt, "loop_cpu_ms": cpu / max(n, 1) * 1e3}


def _stabilize_job(cfg: DictConfig, clip: Path, out: Path) -> dict[str, Any]:
    from fwstab.apps.stabilize import method_and_options
    from fwstab.stabilize.api import stabilize_source
    from fwstab.warp.backends import isa, resolve_kernel

    overrides = [
        f"method={cfg.stabilize_method}",
        f"warp/zoom={cfg.stabilize_zoom}",
        "overwrite=true",
        "path_plot=false",
        f"encoder.preset={cfg.preset}",
        f"encoder.crf={cfg.crf}",
        f"warp.kernel={cfg.kernel}",
        *[str(o) for o in cfg.stabilize_overrides],
    ]
    method, options = method_and_options(overrides)
    t0 = time.perf_counter()
    res = stabilize_source(clip, method, out, options)
    total = time.perf_counter() - t0
    st = res.stats
    kernel = resolve_kernel(options.warp.kernel)[0]
    return {
        "frames": st.frames,
        "seconds": st.seconds,
        "fps": st.fps,
        "end_to_end_fps": st.frames / total,
        "loop_cpu_ms": st.cpu_seconds / max(st.frames, 1) * 1e3,
        "kernel": kernel + (f" ({isa()})" if kernel == "native" else ""),
    }


def run_job(cfg: DictConfig) -> dict[str, Any]:
    clip, out = Path(cfg.clip), Path(cfg.work_dir) / f"{cfg.job}.mp4"
    out.parent.mkdir(parents=True, exist_ok=True)
    ru0 = resource.getrusage(resource.RUSAGE_SELF)
    if cfg.job == "baseline":
        r = plain_transcode(clip / "video.mp4", out, str(cfg.preset), int(cfg.crf))
    elif cfg.job == "stabilize":
        r = _stabilize_job(cfg, clip, out)
    else:
        raise InputError(None, f"job must be baseline or stabilize, got {cfg.job!r}")
    out.unlink(missing_ok=True)
    ru1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    r["cpu_ms_per_frame"] = cpu / max(r["frames"], 1) * 1e3  # all threads; includes set-up for stabilize
    r["max_rss_mb"] = _max_rss_mb()
    return r


def _quoted(s: str) -> str:
    """``s`` as a quoted string of Hydra's override grammar (an ``a=b`` item inside a list)."""
    return "'" + s.replace("\\", "\\\\").replace("'", "\\'") + "'"


def _subprocess_job(job: str, kernel: str, clip: Path, cfg: DictConfig) -> dict[str, Any]:
    args = [
        sys.executable,
        "-m",
        "fwstab.benchmark.throughput",
        f"job={job}",
        f"kernel={kernel}",
        f"clip={clip}",
        f"work_dir={cfg.work_dir}",
        f"stabilize_method={cfg.stabilize_method}",
        f"stabilize_zoom={cfg.stabilize_zoom}",
        f"preset={cfg.preset}",
        f"crf={cfg.crf}",
        "hydra.output_subdir=null",
        f"hydra.run.dir={Path(cfg.work_dir) / 'hydra'}",
        "stabilize_overrides=[" + ",".join(_quoted(str(o)) for o in cfg.stabilize_overrides) + "]",
    ]
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        tail = " ".join(r.stderr.strip().splitlines()[-3:])
        raise InputError(None, f"benchmark job {job} failed (exit {r.returncode}): {tail}")
    for line in r.stdout.splitlines():
        if line.startswith(_MARK):
            return json.loads(line[len(_MARK) :])
    raise InputError(None, f"benchmark job {job} printed no result")


def benchmark(cfg: DictConfig) -> dict[str, Any]:
    if cfg.job is not None:  # a child process: one job, one result line
        r = run_job(cfg)
        print(_MARK + json.dumps(r), flush=True)
        return r
    clip = Path(cfg.clip) if cfg.clip else synthetic_clip(cfg)
    from fwstab.io.video import probe_video

    info = probe_video(clip / "video.mp4")
    out: dict[str, Any] = {}
    if cfg.process:
        from fwstab.benchmark.process import print_process_table, run_processes

        out["process"] = run_processes(clip, cfg)
        title = (
            f"{info.width}x{info.height} @ {float(info.fps):g} fps, {info.n_frames} frames ({clip}); libx264 "
            f"{cfg.preset} crf {cfg.crf}; median of {cfg.repeats}"
        )
        print_process_table(out["process"], info.n_frames, title)
        if not cfg.loop:
            return out
    kernels = [str(k) for k in cfg.kernels]
    if not kernels or len(set(kernels)) != len(kernels):
        raise InputError(None, f"kernels must list distinct warp kernels, got {kernels}")
    jobs = [("baseline", "baseline", "auto")] + [(f"stabilize:{k}", "stabilize", k) for k in kernels]
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name, _, _ in jobs}
    for k in range(max(1, int(cfg.repeats))):
        for name, job, kernel in jobs:
            if cfg.isolate:
                r = _subprocess_job(job, kernel, clip, cfg)
            else:
                r = run_job(OmegaConf.merge(cfg, {"job": job, "kernel": kernel, "clip": str(clip)}))
            runs[name].append(r)
            print(f"[{k + 1}/{cfg.repeats}] {name}: {r['fps']:.1f} fps, {r['max_rss_mb']:.0f} MB", flush=True)
    summary = _summarize(runs)
    _print_table(summary, info, clip, cfg)
    return {**summary, **out}


def _summarize(runs: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """Medians per job; per stabilize job its fps ratio to the baseline of the same repeat (``ratios``) and
    their median (``ratio``)."""
    from fwstab.benchmark.process import medians_with_ratios

    return medians_with_ratios(runs, "baseline", lambda b, s: s["fps"] / b["fps"])


def _print_table(s: dict[str, Any], info, clip: Path, cfg: DictConfig) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(
        title=f"throughput: {info.width}x{info.height} @ {float(info.fps):g} fps, {info.n_frames} frames "
        f"({clip}); libx264 {cfg.preset} crf {cfg.crf}; median of {cfg.repeats}"
    )
    cols = ("job", "frames", "seconds", "fps", "end-to-end fps", "x baseline", "loop CPU ms/frame", "CPU x baseline")
    for col in (*cols, "job CPU ms/frame", "peak RSS (MB)"):
        t.add_column(col, justify="right")
    b = s["baseline"]
    t.add_row(
        "decode+encode",
        str(int(b["frames"])),
        f"{b['seconds']:.2f}",
        f"{b['fps']:.1f}",
        "",
        "1.00",
        f"{b['loop_cpu_ms']:.1f}",
        "1.00",
        f"{b['cpu_ms_per_frame']:.1f}",
        f"{b['max_rss_mb']:.0f}",
    )
    stab = [(job, st) for job, st in s.items() if job.startswith("stabilize:")]
    for _, st in stab:
        t.add_row(
            f"stabilize ({cfg.stabilize_method}, {st['kernel']})",
            str(int(st["frames"])),
            f"{st['seconds']:.2f}",
            f"{st['fps']:.1f}",
            f"{st['end_to_end_fps']:.1f}",
            f"{st['ratio']:.2f}",
            f"{st['loop_cpu_ms']:.1f}",
            f"{b['loop_cpu_ms'] / st['loop_cpu_ms']:.2f}",
            f"{st['cpu_ms_per_frame']:.1f}",
            f"{st['max_rss_mb']:.0f}",
        )
    Console(width=160).print(t)
    print(
        "x baseline: median over the repeats of each stabilize job's fps over the baseline run of the same repeat; "
        "loop CPU: the process's CPU time (all threads) in the decode -> (warp ->) encode loop per frame, and "
        "the baseline's over it (less sensitive to other load on the machine than wall-clock fps); job CPU: the "
        "whole job's (for stabilize including the sync and set-up)"
    )
    for _, st in stab:
        ok_r = "meets" if st["ratio"] >= 0.75 else "misses"
        ok_m = "meets" if st["max_rss_mb"] <= 1536 else "misses"
        print(
            f"{st['kernel']} kernel: ratio {st['ratio']:.2f}x ({ok_r} the 0.75x target; per repeat: "
            + ", ".join(f"{r:.2f}" for r in st["ratios"])
            + f"); peak memory {st['max_rss_mb']:.0f} MB ({ok_m} the 1.5 GB target)"
        )


main = hydra_app("benchmark_throughput")(benchmark)

if __name__ == "__main__":
    main()

r"""``fwstab live source=<file | clip | - | URL | device> imu=<udp://... | serial | - | mavlink:... | log> out=...``

Stabilizes a live video and IMU stream with a bounded latency: each frame's real camera from the IMU as it
arrives, its virtual camera ``L = method.lookahead`` frames later (the causal smoother, speed-adaptive, pulled
toward the real camera so the crop stays inside the source at the fixed ``zoom``), warped by the stabilize
warp (rolling shutter, lens) and encoded or sent at once. ``method=model``: the online network instead (the
shipped ``online`` weights unless ``method.checkpoint=``; an offline network is refused), run frame by frame
(:mod:`fwstab.live.model`), each frame output ``model_lookahead`` frames after it arrived. Per frame the
latency from arrival to output is measured; a status line shows it live, the end of the run its median / p99.

Examples::

    fwstab live source=udp://0.0.0.0:5600 imu=udp://0.0.0.0:5601 lens=walksnail.json out=flight-live.mp4
    fwstab live source=/dev/video0 imu=/dev/ttyACM0 lens=cam.json out=udp://192.168.1.10:5602
    fwstab live source=udp://0.0.0.0:5600 imu=udp://0.0.0.0:5601 lens=cam.json out=rtp://10.0.0.2:5604 out_sdp=a.sdp
    fwstab live source=data/synth-small/clips/roll-0000 realtime=true out=roll-live.mp4   # a replay
    fwstab live source=flight.mp4 imu=flight.csv lens=walksnail.json sync.mode=auto out=live.mp4
    fwstab live source=data/synth-small/clips/roll-0000 method=model out=roll-model.mp4   # the online network

IMU packets: one sample per line (serial, pipe) or per UDP datagram: ``t,gx,gy,gz[,ax,ay,az]``, seconds on
the sender's clock, rad/s, m/s^2. Late, reordered, missing and malformed packets are counted (reported at the
end); a frame the IMU does not reach in time, or inside a gap of the log, takes its rotation from the
optical flow (:mod:`fwstab.live.bridge`; where the flow cannot tell, the last orientation is held).
``orientation=auto`` with ``sync.mode=auto``: the IMU's axes chosen by the start-up sync (:mod:`fwstab.live.sync`;
the frames until then unstabilized). The source ending or going silent for ``stall_s``, Ctrl-C and SIGTERM end
the run with a finalised, playable output (exit status 0, 130, 143).
The machinery: :mod:`fwstab.live`.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import hydra_app
from fwstab.config import to_dataclass
from fwstab.errors import InputError, Terminated
from fwstab.io.encoder import EncoderSettings
from fwstab.live.bridge import BridgeOptions
from fwstab.live.feed import is_replay, live_feed, replay_feed
from fwstab.live.run import LiveOptions, LiveResult, run_live
from fwstab.live.sync import SyncOptions
from fwstab.live.video import check_output, source_kind
from fwstab.methods import build_method

log = logging.getLogger(__name__)
MODEL_TARGET = "fwstab.methods.model.Model"

APP_KEYS = (
    "source",
    "source_format",
    "imu",
    "out",
    "lens",
    "orientation",
    "readout",
    "time_offset",
    "realtime",
    "stall_s",
    "output_size",
    "method",
    "hydra",
    "mavlink",
)


def live_options(cfg: DictConfig) -> LiveOptions:
    node = OmegaConf.to_container(cfg, resolve=True)
    for k in APP_KEYS:
        node.pop(k, None)
    enc = to_dataclass(EncoderSettings, node.pop("encoder", {}), "live.encoder").check()
    sync = to_dataclass(SyncOptions, node.pop("sync", {}), "live.sync")
    bridge = to_dataclass(BridgeOptions, node.pop("bridge", {}), "live.bridge")
    opts = to_dataclass(LiveOptions, node, "live")
    from dataclasses import replace

    return replace(opts, encoder=enc, sync=sync, bridge=bridge)


def report(res: LiveResult) -> None:
    s = res.summary()
    log.info(
        f"wrote {res.out}: {s['frames_out']} of {s['frames_in']} frames ({s['dropped']} dropped) in "
        f"{s['seconds']:.1f} s "
        f"({s['fps_out']:.1f} fps); latency median {s['latency_median_ms']:.1f} ms, p99 {s['latency_p99_ms']:.1f} ms, "
        f"max {s['latency_max_ms']:.1f} ms (target {s['budget_ms']:.0f} ms: the look-ahead + 15 ms); CPU "
        f"{s['cpu_ms_per_frame']:.1f} ms per frame; ended: {s['end']}"
    )
    log.info(
        f"IMU: {s['imu']}; frames with the orientation held: {s['imu_held_frames']}, bridged from the optical "
        f"flow: {s['imu_bridged_frames']}"
    )
    n = s["orientation_pending_frames"]
    if s["orientation"] is None:
        log.warning(
            f"orientation=auto: the sync search could not tell the IMU orientation; all {n} frames are unstabilized "
            "(more rotation at start-up, or orientation=<string>)"
        )
    elif n:
        log.info(f"orientation=auto: IMU orientation {s['orientation']} (the first {n} frames unstabilized)")
    log.info(f"path: {s['path_pulled']} frames pulled toward the real camera, {s['path_outside']} beyond the crop")
    if res.sync:
        first, last = res.sync[0], res.sync[-1]
        log.info(f"sync: {len(res.sync)} estimates, offset {first[1] * 1e3:.1f} -> {last[1] * 1e3:.1f} ms")


def live(cfg: DictConfig) -> LiveResult:
    for key in ("source", "out"):
        if OmegaConf.is_missing(cfg, key) or cfg[key] in (None, ""):
            raise InputError(None, f"{key}=<...> is required")
    opts = live_options(cfg)
    if cfg.orientation == "auto" and opts.sync.mode != "auto":
        raise InputError(None, "orientation=auto is chosen by the start-up sync: it needs sync.mode=auto")
    if str(cfg.out) == "-":  # the video goes to standard output: the messages to standard error
        sys.stdout = sys.stderr
    model = None
    if str(cfg.method.get("_target_", "")) == MODEL_TARGET:  # the network frame by frame (fwstab.live.model)
        node = cfg.method
        if node.get("checkpoint") in (None, ""):
            from fwstab.weights import ONLINE_NAME, shipped_checkpoint

            node = OmegaConf.merge(node, {"checkpoint": str(shipped_checkpoint(ONLINE_NAME))})
        model, stream = build_method(node), None
        from fwstab.live.model import online_problem

        problem = online_problem(model.net)
        if problem is not None:
            raise InputError(model.checkpoint, problem)
    else:
        method = build_method(cfg.method)
        stream = method.path_stream() if hasattr(method, "path_stream") else None
        if stream is None:
            raise InputError(
                None, f"live needs a method with a bounded look-ahead (method=causal | model), not {method.name}"
            )
    source, imu = str(cfg.source), None if cfg.imu is None else str(cfg.imu)
    if source == "-" and imu == "-":
        raise InputError(None, "source=- and imu=- cannot both read standard input (imu=udp://, a fifo, a device)")
    check_output(str(cfg.out), opts.overwrite, (source, imu))
    kw: dict[str, Any] = dict(
        lens=_plain(cfg.lens),
        orientation=cfg.orientation,
        readout=cfg.readout,
        time_offset=cfg.time_offset,
        realtime=bool(cfg.realtime),
        stall_s=float(cfg.stall_s),
    )
    if is_replay(source, imu):
        feed = replay_feed(source, imu, **kw)
    elif imu is None and source_kind(source) == "file" and not Path(source).exists():
        raise InputError(source, "source not found (a video file or clip folder, -, a URL or a /dev/video device)")
    elif imu is None:
        raise InputError(None, "a live source needs imu=<udp://host:port | serial device | - | mavlink:... | log>")
    else:
        mav = OmegaConf.to_container(cfg.mavlink, resolve=True) if cfg.get("mavlink") is not None else None
        feed = live_feed(source, imu, source_format=cfg.source_format, mavlink=mav, **kw)
    size = None if cfg.output_size is None else tuple(int(v) for v in cfg.output_size)
    try:
        res = run_live(feed, stream, str(cfg.out), opts, size, model)  # type: ignore[arg-type]
    except (KeyboardInterrupt, Terminated) as err:
        got = getattr(err, "live_result", None)
        if got is None:
            raise
        report(got)
        _save_path(got, opts, str(cfg.out))
        raise SystemExit(130 if isinstance(err, KeyboardInterrupt) else 143) from None
    report(res)
    _save_path(res, opts, str(cfg.out))
    return res


def _plain(v: Any) -> Any:
    return OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v


def _save_path(res: LiveResult, opts: LiveOptions, out: str) -> None:
    from fwstab.live.video import output_kind
    from fwstab.metrics.evaluate import save_virtual_path

    if not opts.path_file or output_kind(out) != "file" or not len(res.t):
        return
    p = Path(out)
    save_virtual_path(p.with_name(f"{p.stem}.path.npz"), res.t, res.q_virtual, q_real=res.q_real)


main = hydra_app("live")(live)

if __name__ == "__main__":
    main()

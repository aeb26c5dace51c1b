"""Shared test helpers: the repository root, and where the read-only ``../shared`` data lives (skip when it is
absent). Importable from every test module (``pythonpath`` in pyproject.toml)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

#: the repository root
REPO = Path(__file__).resolve().parents[1]
#: ``../shared`` beside the repository root (override with ``FWSTAB_SHARED``).
SHARED = Path(os.environ.get("FWSTAB_SHARED", REPO.parent / "shared"))


def shared_dir(*parts: str) -> Path:
    """``SHARED / parts``; skips the calling test with a clear reason when it does not exist."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared data not found: {p} (the ../shared folder is absent here)")
    return p


def tiny_prepared_dataset(root: Path, synth_overrides: list[str]) -> tuple[Path, Any]:
    """Synthesize a 160x90 dataset at ``root`` (``synth_overrides``: splits, duration, foreground, ...) and prepare
    it with small cached sizes and Farneback flow; returns ``(root, the prepare config)``."""
    from hydra import compose, initialize_config_module

    from fwstab.apps.prepare import prepare
    from fwstab.apps.synthesize import synthesize

    with initialize_config_module("fwstab.conf", version_base="1.3"):
        video = ["synth.video.width=160", "synth.video.height=90"]
        synthesize(compose("synthesize", overrides=[f"out={root}", *video, *synth_overrides]))
        pcfg = compose(
            "prepare",
            overrides=[
                f"data={root}",
                "motion.prepare.store_size=[32,56]",
                "motion.prepare.frames_size=[32,56]",
                "motion.prepare.working_width=160",
                "motion/flow=farneback",
            ],
        )
        prepare(pcfg)
    return root, pcfg


def tiny_one_second_dataset(tmp_path_factory: Any, name: str) -> tuple[Path, Any]:
    """One 1 s train clip and one val clip (160x90), prepared, under a fresh temporary folder ``name``."""
    root = tmp_path_factory.mktemp(name) / "ds"
    return tiny_prepared_dataset(
        root, ["splits.train=1", "splits.val=1", "splits.test=0", "synth.video.duration_s=1.0"]
    )


def tiny_train_cfg(
    root: Path, pcfg: Any, out: Path, overrides: list[str] | tuple[str, ...] = (), config: str = "train"
) -> Any:
    """A ``train`` config (or one that composes it, e.g. ``benchmark_training``) for a
    :func:`tiny_prepared_dataset`: 12-frame windows, batch 2, a 32-wide network, no progress bar, no test or
    final evaluation (``overrides`` last), writing to ``out``."""
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose(
            config,
            overrides=[
                f"data={root}",
                "window.length=12",
                "window.stride=6",
                "loader.batch_size=2",
                "trainer.log_every_n_steps=1",
                "trainer.check_val_every_n_epoch=1",
                "trainer.enable_progress_bar=false",
                "test_after_fit=false",
                "final_eval=false",
                "clip_scores=false",
                "steps_scale=1.0",  # the tests give their stages' steps exactly
                "model.dim=32",
                *overrides,
            ],
        )
    OmegaConf.set_struct(cfg, False)
    cfg.motion = pcfg.motion
    cfg.out_dir = str(out)
    cfg.tensorboard.root, cfg.tensorboard.name = str(out / "tb"), "run"
    return cfg


def tb_dir(out: Path) -> Path:
    """The TensorBoard folder of a :func:`tiny_train_cfg` run writing to ``out``."""
    return out / "tb" / "run" / out.name


def lens_json(clip: Path, readout_ms: float | None = None) -> dict:
    """The synthetic clip's camera (``meta.yaml``) as a Gyroflow lens profile; ``readout_ms``: its
    ``frame_readout_time`` (None: no readout line)."""
    import yaml

    m = yaml.safe_load((clip / "meta.yaml").read_text())["camera"]
    k = [[m["fx"], 0, m["cx"]], [0, m["fy"], m["cy"]], [0, 0, 1]]
    out = {
        "calib_dimension": {"w": m["width"], "h": m["height"]},
        "fisheye_params": {"camera_matrix": k, "distortion_coeffs": list(m["dist"])},
        "distortion_model": "opencv_fisheye",
    }
    if readout_ms is not None:
        out["frame_readout_time"] = readout_ms
    return out


def reencode_with_keyframes(video: Path, out: Path, gop: int, crf: int = 18, bframes: int | None = None) -> None:
    """``video`` re-encoded (H.264, 30 fps, 160x90) with a keyframe every ``gop`` frames (and ``bframes`` B-frames:
    display order differs from decode order), so the frames can be read in ranges."""
    import av

    from fwstab.io.video import iter_frames

    with av.open(str(out), "w") as c:
        s = c.add_stream("libx264", rate=30)
        s.width, s.height, s.pix_fmt = 160, 90, "yuv420p"
        s.options = {"crf": str(crf), "preset": "veryfast", "g": str(gop), "keyint_min": str(gop)}
        if bframes is not None:
            s.options = {**s.options, "bf": str(bframes)}
        for _, _, img in iter_frames(video):
            for pkt in s.encode(av.VideoFrame.from_ndarray(img, format="bgr24")):
                c.mux(pkt)
        for pkt in s.encode():
            c.mux(pkt)


def with_frames_edited(clip_dir: Path, edit: Any) -> None:
    """``clip_dir``'s ``video.mp4`` re-encoded in place (H.264, its size and rate) with each frame's 4:2:0 planes
    replaced by ``edit(index, planes)`` (a ``(3 h / 2, w)`` uint8 array)."""
    import av

    src, dst = clip_dir / "video.mp4", clip_dir / "video-edited.mp4"
    with av.open(str(src)) as ic, av.open(str(dst), "w") as oc:
        vs = ic.streams.video[0]
        os_ = oc.add_stream("libx264", rate=vs.average_rate)
        os_.width, os_.height, os_.pix_fmt = vs.codec_context.width, vs.codec_context.height, "yuv420p"
        for i, f in enumerate(ic.decode(video=0)):
            img = edit(i, f.to_ndarray(format="yuv420p"))
            for pkt in os_.encode(av.VideoFrame.from_ndarray(img, format="yuv420p")):
                oc.mux(pkt)
        for pkt in os_.encode():
            oc.mux(pkt)
    dst.replace(src)


def ctrl_c_default() -> None:
    """``preexec_fn`` for a child the test interrupts with SIGINT: the default disposition restored. A test run
    started in the background by a shell inherits SIGINT ignored, and Python then installs no Ctrl-C handler
    in the child (the signal would be lost and the run end normally)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def wingbeat_rate(t, beat_s: float = 0.25):
    """A wing beat (period ``beat_s``) over slower, non-periodic turns: rad/s ``(N, 3)`` at times ``t``."""
    import numpy as np

    beat = 2 * np.pi / beat_s
    return np.stack(
        [
            0.6 * np.sin(beat * t) + 0.4 * np.sin(1.3 * t),
            0.4 * np.cos(beat * t + 0.4) + 0.3 * np.cos(2.9 * t + 1.0),
            0.2 * np.sin(beat * t + 1.1) + 0.2 * np.sin(0.7 * t + 2 * np.sin(0.3 * t)),
        ],
        -1,
    )


def turn_error_deg(imu, t_true, rate, t0: float, t1: float) -> float:
    """Largest angle between the rotation from ``t0`` to any instant up to ``t1``, integrated from ``imu`` and
    from the true ``rate`` sampled at ``t_true``."""
    import math

    import numpy as np

    from fwstab.geometry.rotations import qangle, qconj, qmul
    from fwstab.imu.integrate import OrientationTrack, integrate_gyro

    s = np.linspace(t0, t1, 60)
    est = OrientationTrack(imu.t, integrate_gyro(imu.t, imu.gyro))
    tru = OrientationTrack(t_true, integrate_gyro(t_true, rate))
    a = qmul(qconj(est.at(np.full_like(s, t0))), est.at(s))
    b = qmul(qconj(tru.at(np.full_like(s, t0))), tru.at(s))
    return math.degrees(float(qangle(qmul(qconj(a), b)).max()))

"""python -m fwstab.stabilize: residual rotation / rolling-shutter wobble with the true orientations, end to end
(frame count, fps, timestamps, side by side, path plot, audio), methods, and the bad-input rules."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import av
import numpy as np
import pytest
import torch
import yaml
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from fwstab.apps.stabilize import stabilize
from fwstab.data import Clip
from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_to_matrix
from fwstab.geometry.rolling_shutter import mid_row_time
from fwstab.methods.contract import Method, WarpPlan
from fwstab.methods.smoother import SmootherMethod
from fwstab.methods.vidstab import vidstab_available
from fwstab.stabilize import stabilize_source
from fwstab.stabilize.options import options_from_config
from fwstab.synth.generate import ClipSpec, VideoConfig
from fwstab.warp.backends.opencv import maps_from_grid
from fwstab.warp.core import interp_rows, output_K
from fwstab.warp.grid import GridOptions, auto_step, iter_grids

torch.set_num_threads(1)
W, H, FPS, N = 640, 360, 30.0, 15


@pytest.fixture(scope="module")
def clip_dir(synthetic_clip) -> Path:
    return synthetic_clip(ClipSpec("open_space", 5, VideoConfig(width=W, height=H, fps=FPS, duration_s=N / FPS)))


def _cfg(overrides: list[str]):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        return compose("stabilize", overrides=overrides)


def _frames(path: Path) -> tuple[list[np.ndarray], list[float], float]:
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        fr = list(c.decode(s))
        return (
            [f.to_ndarray(format="gray").astype(np.float32) for f in fr],
            [float(f.pts * f.time_base) for f in fr],
            float(s.average_rate),
        )


class TrueRowsFixed(Method):
    """A method whose plan is the synthetic clip's TRUE per-row orientations and a fixed
    virtual camera (frame 0's true mid-row orientation)."""

    uses_imu = False

    def __init__(self, clip_dir: Path) -> None:
        self.rows = np.load(clip_dir / "gt" / "rows.npy").astype(np.float64)  # (N, H, 4), every row

    def plan(self, ctx) -> WarpPlan:
        a, b = ctx.frames
        assert len(ctx.rows) == H  # warp.rows = H: the true orientation of every row
        q_rows = self.rows[a:b][:, np.round(ctx.rows).astype(int)]
        q_v = np.repeat(self.rows[a, H // 2][None], b - a, axis=0)
        t = mid_row_time(ctx.source.t_start[a:b], H, ctx.source.readout)
        return WarpPlan(t, q_v, q_rows, q_rows[:, H // 2], q_v)


def _world_rays(clip_dir: Path, q_virtual: np.ndarray, zoom: float = 1.0):
    """World direction seen at output pixels on the top, middle and bottom rows of every output frame,
    mapping output pixels through the warp's maps and back through the TRUE per-row orientations."""
    clip = Clip.load(clip_dir)
    cam = clip.camera
    rows = np.load(clip_dir / "gt" / "rows.npy").astype(np.float64)
    K = output_K(cam, zoom)
    gx, gy = np.meshgrid(np.arange(0, W, 7), np.array([3, H // 2, H - 4]))
    world, valid = [], []
    grids = iter_grids(cam, K, q_virtual, rows, width=W, height=H, options=GridOptions(step=auto_step(W)))
    for i, g in enumerate(grids):
        src = torch.as_tensor(maps_from_grid(g, fixed_point=True).dense()[gy, gx].astype(np.float64))
        q = interp_rows(torch.as_tensor(rows[i]), src[..., 1].reshape(-1), H).reshape(*src.shape[:-1], 4)
        world.append((quat_to_matrix(q) @ cam.unproject(src)[..., None])[..., 0])
        valid.append((src[..., 0] >= 0) & (src[..., 0] <= W - 1) & (src[..., 1] >= 0) & (src[..., 1] <= H - 1))
    return torch.stack(world), torch.stack(valid), rows


def _deg(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return torch.rad2deg(torch.acos((a * b).sum(-1).clamp(-1.0, 1.0)))


def test_true_rows_fixed_camera_has_no_residual_rotation_or_wobble(clip_dir):
    rows = np.load(clip_dir / "gt" / "rows.npy").astype(np.float64)
    q_fixed = np.repeat(rows[0, H // 2][None], N, axis=0)
    world, valid, _ = _world_rays(clip_dir, q_fixed)
    assert valid.float().mean() > 0.9
    # per frame: what each output pixel sees does not move from frame to frame
    both = valid[1:] & valid[:-1]
    per_frame = _deg(world[1:], world[:-1])[both]
    # per row: every row (top / middle / bottom) sees what the fixed virtual camera's ray points at
    K = output_K(Clip.load(clip_dir).camera, 1.0)
    gx, gy = np.meshgrid(np.arange(0, W, 7), np.array([3, H // 2, H - 4]))
    ray = torch.as_tensor(
        np.stack(
            [(gx - K[0, 2].item()) / K[0, 0].item(), (gy - K[1, 2].item()) / K[1, 1].item(), np.ones(gx.shape)], -1
        )
    )
    target = (quat_to_matrix(torch.as_tensor(q_fixed[0])) @ ray[..., None])[..., 0]
    per_row = _deg(world, (target / target.norm(dim=-1, keepdim=True))[None].expand_as(world))[valid]
    print(f"residual rotation per frame max {per_frame.max():.4f} deg, per-row residual max {per_row.max():.4f} deg")
    assert per_frame.max() < 0.05
    assert per_row.max() < 0.05
    # the check discriminates: without correction (virtual = each frame's real mid row) pixels move by degrees
    world_raw, valid_raw, _ = _world_rays(clip_dir, rows[:, H // 2])
    both = valid_raw[1:] & valid_raw[:-1]
    assert _deg(world_raw[1:], world_raw[:-1])[both].mean() > 20 * per_frame.mean()


def test_true_rows_fixed_camera_output_frames_stand_still(clip_dir, tmp_path):
    cfg = _cfg(
        [
            f"input={clip_dir}",
            f"out={tmp_path / 'fixed.mp4'}",
            "warp/zoom=fixed",
            "warp.zoom.zoom=1.2",
            f"warp.rows={H}",
            "path_plot=false",
            "encoder.crf=12",
        ]
    )
    res = stabilize_source(clip_dir, TrueRowsFixed(clip_dir), cfg.out, options_from_config(cfg))
    out, _, _ = _frames(res.out)
    inp, _, _ = _frames(clip_dir / "video.mp4")
    assert len(out) == len(inp) == N
    inner = (slice(H // 10, -H // 10), slice(W // 10, -W // 10))
    d_out = np.mean([np.abs(a - b)[inner].mean() for a, b in zip(out[1:], out[:-1], strict=True)])
    d_in = np.mean([np.abs(a - b)[inner].mean() for a, b in zip(inp[1:], inp[:-1], strict=True)])
    print(f"mean |frame difference|: input {d_in:.2f}, output {d_out:.2f} grey levels")
    assert d_out < 0.35 * d_in


def test_end_to_end_gyroflow_default(clip_dir, tmp_path):
    out = tmp_path / "stab.mp4"
    res = stabilize(_cfg([f"input={clip_dir}", f"out={out}", "side_by_side=true"]))
    frames, t_out, fps = _frames(out)
    _, t_in, fps_in = _frames(clip_dir / "video.mp4")
    assert len(frames) == N and fps == pytest.approx(fps_in) and np.allclose(t_out, t_in, atol=1e-4)
    assert frames[0].shape == (H, W)
    sbs = tmp_path / "stab.sbs.mp4"
    with av.open(str(sbs)) as c:
        s = c.streams.video[0]
        assert (s.codec_context.width, s.codec_context.height) == (W, H // 2) and s.frames == N
    png = tmp_path / "stab.path.png"
    assert png.stat().st_size > 10_000 and res.path_png == png
    assert res.zoom is not None and res.zoom.min() >= 1.0 and res.plan.plot_intended is not None
    assert not list(tmp_path.glob(".*tmp*"))


def test_other_methods_and_output_size(clip_dir, tmp_path):
    for method in ("plain3d", "none", "flow_only"):
        out = tmp_path / f"{method}.mp4"
        stabilize(
            _cfg(
                [
                    f"input={clip_dir}",
                    f"out={out}",
                    f"method={method}",
                    "path_plot=false",
                    "output_size=[320,180]",
                    "warp.kernel=opencv",  # the OpenCV path (fixed-point maps) through the pipeline
                    "warp.fixed_point=true",
                ]
            )
        )
        frames, _, _ = _frames(out)
        assert len(frames) == N and frames[0].shape == (180, 320)
    with pytest.raises(InputError, match="aspect"):
        stabilize(_cfg([f"input={clip_dir}", f"out={tmp_path / 'x.mp4'}", "output_size=[320,320]"]))


def test_warp_kernels_agree_end_to_end(clip_dir, tmp_path):
    """The native kernel and dense maps + cv2.remap give the same video (to the encoder's and a grey level's
    rounding); an unknown kernel is a one-line error."""
    from fwstab.warp.backends import native

    if not native.available():
        pytest.skip("fwstab.warp._kernel is not built (no C compiler)")
    frames = {}
    for kernel in ("native", "opencv"):
        out = tmp_path / f"{kernel}.mp4"
        args = [f"input={clip_dir}", f"out={out}", f"warp.kernel={kernel}", "path_plot=false", "encoder.crf=10"]
        stabilize(_cfg(args))
        frames[kernel] = np.stack(_frames(out)[0])
    mse = np.mean((frames["native"] - frames["opencv"]) ** 2)
    psnr = 10 * np.log10(255.0**2 / mse)
    assert psnr > 40, psnr
    moved = np.mean((frames["native"] - np.stack(_frames(clip_dir / "video.mp4")[0])) ** 2)
    assert 10 * np.log10(255.0**2 / moved) < 30  # the warp did move the pixels
    with pytest.raises(InputError, match=r"warp\.kernel must be one of"):
        stabilize(_cfg([f"input={clip_dir}", f"out={tmp_path / 'k.mp4'}", "warp.kernel=gpu"]))


@pytest.mark.parametrize("method", ["gyroflow_default", "flow_only"])
def test_saved_path_implies_the_correction_the_warp_used(clip_dir, tmp_path, method):
    """``<out>.path.npz`` holds real and virtual in one frame: ``q_real^-1 q_virtual`` is the per-frame
    correction of the warp (for flow_only the warp's input *is* that correction, in each frame's own camera)."""
    from fwstab.geometry.rotations import qangle, relative_to_real
    from fwstab.metrics.evaluate import default_path_file, load_virtual_path

    out = tmp_path / f"{method}.mp4"
    res = stabilize(_cfg([f"input={clip_dir}", f"out={out}", f"method={method}", "path_plot=false"]))
    p = load_virtual_path(default_path_file(out))
    saved = relative_to_real(p["q_real"], p["q_virtual"])
    plan = res.plan
    used = plan.q_virtual if method == "flow_only" else relative_to_real(plan.plot_real, plan.q_virtual)
    assert np.degrees(qangle(relative_to_real(saved, used))).max() < 1e-6
    assert np.degrees(qangle(saved)).max() > 0.1  # a real correction, not the identity


def test_bare_video_with_imu_csv_and_lens(clip_dir, tmp_path):
    meta = yaml.safe_load((clip_dir / "meta.yaml").read_text())
    cfg = _cfg(
        [
            f"input={clip_dir / 'video.mp4'}",
            f"imu={clip_dir / 'imu.csv'}",
            f"readout={meta['readout']}",
            f"out={tmp_path / 'bare.mp4'}",
            "path_plot=false",
        ]
    )
    cfg.lens = OmegaConf.create(meta["camera"])
    res = stabilize(cfg)
    assert res.frames == (0, N) and len(_frames(res.out)[0]) == N
    cfg = _cfg([f"input={clip_dir / 'video.mp4'}", f"imu={clip_dir / 'imu.csv'}", f"out={tmp_path / 'b2.mp4'}"])
    with pytest.raises(InputError, match="lens"):
        stabilize(cfg)
    with pytest.raises(InputError, match="no imu= given and the video carries no motion data"):
        stabilize(_cfg([f"input={clip_dir / 'video.mp4'}", f"out={tmp_path / 'b3.mp4'}"]))
    cfg = _cfg(
        [f"input={clip_dir / 'video.mp4'}", "method=flow_only", f"out={tmp_path / 'b4.mp4'}", "path_plot=false"]
    )  # an IMU-free method takes a bare video without an IMU log
    cfg.lens = OmegaConf.create(meta["camera"])
    assert len(_frames(stabilize(cfg).out)[0]) == N


def _copy_clip(clip_dir: Path, dst: Path) -> Path:
    shutil.copytree(clip_dir, dst)
    return dst


def test_imu_shorter_than_video(clip_dir, tmp_path):
    d = _copy_clip(clip_dir, tmp_path / "short")
    lines = (d / "imu.csv").read_text().splitlines()
    keep = [lines[0]] + [ln for ln in lines[1:] if float(ln.split(",")[0]) < 0.3]
    (d / "imu.csv").write_text("\n".join(keep) + "\n")
    with pytest.raises(InputError, match=r"covers .*allow_partial"):
        stabilize(_cfg([f"input={d}", f"out={tmp_path / 'a.mp4'}"]))
    assert not (tmp_path / "a.mp4").exists()
    res = stabilize(_cfg([f"input={d}", f"out={tmp_path / 'p.mp4'}", "allow_partial=true", "path_plot=false"]))
    a, b = res.frames
    assert a == 0 and 0 < b < N and any("only frames" in n for n in res.notes)
    frames, t, _ = _frames(res.out)
    assert len(frames) == b - a and t[0] == pytest.approx(0.0, abs=1e-4)


def test_fps_mismatch_warns_and_uses_the_container(clip_dir, tmp_path, caplog):
    d = _copy_clip(clip_dir, tmp_path / "fps")
    meta = yaml.safe_load((d / "meta.yaml").read_text())
    meta["fps"] = 25.0
    (d / "meta.yaml").write_text(yaml.safe_dump(meta))
    res = stabilize(_cfg([f"input={d}", f"out={tmp_path / 'f.mp4'}", "path_plot=false"]))
    assert any("fps 25" in n and "container" in n for n in res.notes)
    assert any("fps 25" in r.getMessage() for r in caplog.records if r.levelname == "WARNING")
    assert _frames(res.out)[2] == pytest.approx(FPS)


def test_output_paths_refused(clip_dir, tmp_path):
    with pytest.raises(InputError, match="is the input video"):
        stabilize(_cfg([f"input={clip_dir}", f"out={clip_dir / 'video.mp4'}", "overwrite=true"]))
    out = tmp_path / "exists.mp4"
    out.write_bytes(b"keep me")
    with pytest.raises(InputError, match="output exists"):
        stabilize(_cfg([f"input={clip_dir}", f"out={out}"]))
    assert out.read_bytes() == b"keep me"
    stabilize(_cfg([f"input={clip_dir}", f"out={out}", "overwrite=true", "path_plot=false"]))
    assert len(_frames(out)[0]) == N


def _with_audio(src: Path, dst: Path) -> int:
    """Remux ``src``'s video with a 1 kHz AAC tone; returns the number of audio packets."""
    n_audio = 0
    with av.open(str(src)) as ic, av.open(str(dst), "w") as oc:
        vin = ic.streams.video[0]
        vout = oc.add_stream_from_template(vin)
        aout = oc.add_stream("aac", rate=48000)
        aout.layout = "mono"
        for pkt in ic.demux(vin):
            if pkt.dts is None:
                continue
            pkt.stream = vout
            oc.mux(pkt)
        total = int(N / FPS * 48000)
        for k in range(0, total, 1024):
            t = (np.arange(k, k + 1024) / 48000.0).astype(np.float32)
            f = av.AudioFrame.from_ndarray((0.2 * np.sin(2 * np.pi * 1000 * t))[None], format="fltp", layout="mono")
            f.sample_rate, f.pts = 48000, k
            for p in aout.encode(f):
                oc.mux(p)
                n_audio += 1
        for p in aout.encode(None):
            oc.mux(p)
            n_audio += 1
    return n_audio


def test_audio_is_passed_through(clip_dir, tmp_path):
    d = _copy_clip(clip_dir, tmp_path / "audio")
    (d / "video.mp4").unlink()
    n_in = _with_audio(clip_dir / "video.mp4", d / "video.mp4")
    res = stabilize(_cfg([f"input={d}", f"out={tmp_path / 'a.mp4'}", "path_plot=false"]))
    with av.open(str(res.out)) as c:
        assert c.streams.audio and c.streams.audio[0].codec_context.name == "aac"
        n_out = sum(1 for p in c.demux(c.streams.audio[0]) if p.size)
    assert res.stats.audio_packets == n_out and n_out >= n_in - 2


def test_vidstab(clip_dir, tmp_path):
    ok, why = vidstab_available()
    if not ok:
        pytest.skip(f"ffmpeg with libvidstab is not available: {why}")
    res = stabilize(_cfg([f"input={clip_dir}", f"out={tmp_path / 'v.mp4'}", "method=vidstab", "side_by_side=true"]))
    frames, _, fps = _frames(res.out)
    assert len(frames) == N and fps == pytest.approx(FPS)
    assert (tmp_path / "v.sbs.mp4").exists() and any("path" in n for n in res.notes)


def test_vidstab_missing_ffmpeg_is_one_clear_error(clip_dir, tmp_path):
    from fwstab.methods.vidstab import ToolMissing

    cfg = _cfg(
        [f"input={clip_dir}", f"out={tmp_path / 'v.mp4'}", "method=vidstab", "method.ffmpeg=/nonexistent/ffmpeg"]
    )
    with pytest.raises(ToolMissing, match="needs ffmpeg with libvidstab"):
        stabilize(cfg)


def test_cli_bad_input_is_one_line(clip_dir, tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "fwstab.stabilize", f"input={clip_dir}", f"out={clip_dir / 'video.mp4'}"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "input video" in lines[0]


def test_auto_sync_finds_the_unknown_imu_offset(clip_dir, tmp_path):
    """meta.yaml says offset 0 (unknown); the stabilizer estimates it from optical flow before warping."""
    import re

    from fwstab.data import Clip

    true = Clip.load(clip_dir).gt().time_offset
    res = stabilize(_cfg([f"input={clip_dir}", f"out={tmp_path / 's.mp4'}", "path_plot=false", "method=fixed"]))
    note = next(n for n in res.notes if n.startswith("sync: IMU offset"))
    est = float(re.search(r"offset ([+-][\d.]+) ms", note).group(1)) / 1e3
    assert abs(est - true) < 2e-3, (est, true, note)
    res0 = stabilize(_cfg([f"input={clip_dir}", f"out={tmp_path / 'm.mp4'}", "path_plot=false", "sync=meta"]))
    assert not any(n.startswith("sync:") for n in res0.notes)
    # sync_window_s: only the first frames are read (11 of 15 here), the offset still found
    res1 = stabilize(_cfg([f"input={clip_dir}", f"out={tmp_path / 'w.mp4'}", "path_plot=false", "sync_window_s=0.333"]))
    note = next(n for n in res1.notes if n.startswith("sync: IMU offset"))
    assert "first 11 of 15 frames" in note, note
    est = float(re.search(r"offset ([+-][\d.]+) ms", note).group(1)) / 1e3
    assert abs(est - true) < 3e-3, (est, true, note)
    with pytest.raises(InputError, match="sync_window_s must be positive"):
        stabilize(_cfg([f"input={clip_dir}", f"out={tmp_path / 'x.mp4'}", "sync_window_s=0"]))
    # sync_pairs: at most ~10 pairs of the 14: every 2nd measured, said in the note, the offset still found
    res2 = stabilize(_cfg([f"input={clip_dir}", f"out={tmp_path / 'p.mp4'}", "path_plot=false", "sync_pairs=10"]))
    note = next(n for n in res2.notes if n.startswith("sync: IMU offset"))
    assert "1 frame pair in 2" in note, note
    est = float(re.search(r"offset ([+-][\d.]+) ms", note).group(1)) / 1e3
    assert abs(est - true) < 3e-3, (est, true, note)
    with pytest.raises(InputError, match="sync_pairs must be at least 10"):
        stabilize(_cfg([f"input={clip_dir}", f"out={tmp_path / 'y.mp4'}", "sync_pairs=3"]))


def test_options_defaults_are_the_app_config_defaults():
    """StabilizeOptions() (the Python API) and the app's composed config (conf/stabilize.yaml) agree."""
    from fwstab.apps.stabilize import method_and_options
    from fwstab.stabilize.options import StabilizeOptions, WarpOptions
    from fwstab.warp.zoom import AdaptiveZoom

    method, opts = method_and_options()
    assert type(method.smoother).__name__ == "GyroflowDefault"
    assert type(opts.warp.zoom) is AdaptiveZoom and vars(opts.warp.zoom) == vars(AdaptiveZoom())
    assert opts == StabilizeOptions(warp=WarpOptions(zoom=opts.warp.zoom))
    # a typo in the options is one error naming the key; an unknown sync mode too
    with pytest.raises(InputError, match=r"stabilize.warp: unknown key\(s\) \['kernal'\]"):
        method_and_options(["+warp.kernal=native"])
    with pytest.raises(InputError, match="sync must be auto or meta"):
        StabilizeOptions(sync="gyro")


def test_a_loaded_source_refuses_input_options(clip_dir, tmp_path):
    from fwstab.data.source import load_source
    from fwstab.smoothing.none import None_
    from fwstab.stabilize.options import StabilizeOptions

    src = load_source(clip_dir, time_offset=0.0)
    with pytest.raises(InputError, match="carries its own lens, time_offset: drop them"):
        stabilize_source(
            src, SmootherMethod(None_()), tmp_path / "o.mp4", StabilizeOptions(time_offset=0.1, lens={"fx": 1})
        )
    assert not (tmp_path / "o.mp4").exists()


def test_the_zoom_note_names_the_frames_and_flow_only_refuses_a_horizon_lock(clip_dir, tmp_path):
    """warp.zoom.max_zoom clamps: the note says which frames; flow_only with horizon_lock is one line before
    anything slow."""
    base = [f"input={clip_dir}", "time_offset=0.0", "sync=meta", "path_plot=false"]
    zoom = ["warp.zoom.max_zoom=1.0", "warp.zoom.margin_px=30"]  # 30 px inside at no zoom: no frame can
    res = stabilize(_cfg([*base, f"out={tmp_path / 'f.mp4'}", *zoom]))
    assert f"{N} frames (frames 0-{N - 1}) need more zoom than max_zoom=1: their crop shows borders" in res.notes
    with pytest.raises(InputError, match="need an IMU"):
        stabilize(_cfg([*base, f"out={tmp_path / 'i.mp4'}", "method=flow_only", "horizon_lock=0.5"]))
    assert not (tmp_path / "i.mp4").exists()

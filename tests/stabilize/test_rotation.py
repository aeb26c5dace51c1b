"""A rotation-tagged video (a phone held upright: coded frames + a display matrix) is stabilized in its coded
frame (where the lens and IMU axes are) and the output carries the same display rotation, so players show it
as they show the input."""

from __future__ import annotations

import shutil
from pathlib import Path

import av
import numpy as np
import pytest

from fwstab.io.video import video_rotation
from fwstab.methods import build_method
from fwstab.stabilize import stabilize_source
from fwstab.stabilize.options import StabilizeOptions
from fwstab.synth.generate import ClipSpec, VideoConfig

W, H, FPS, N = 320, 180, 30.0, 12


def _remux_rotated(src: Path, dst: Path, degrees: int) -> None:
    with av.open(str(src)) as i, av.open(str(dst), "w") as o:
        s = i.streams.video[0]
        t = o.add_stream_from_template(s)
        t.set_display_rotation(degrees)
        for p in i.demux(s):
            if p.dts is None:
                continue
            p.stream = t
            o.mux(p)


def _first_frame(path: Path) -> tuple[int, np.ndarray]:
    with av.open(str(path)) as c:
        f = next(c.decode(video=0))
        return int(round(f.rotation)) % 360, f.to_ndarray(format="gray")


@pytest.mark.parametrize("degrees", [90, 270])
def test_rotation_tag_is_carried_to_the_output(synthetic_clip, tmp_path, degrees):
    base = synthetic_clip(ClipSpec("open_space", 3, VideoConfig(width=W, height=H, fps=FPS, duration_s=N / FPS)))
    clip = Path(shutil.copytree(base, tmp_path / "clip"))
    _remux_rotated(base / "video.mp4", clip / "video.mp4", degrees)
    assert video_rotation(clip / "video.mp4") == degrees
    assert video_rotation(base / "video.mp4") == 0
    out = tmp_path / "o.mp4"
    opts = StabilizeOptions(time_offset=0.0, path_plot=False, side_by_side=True)
    stabilize_source(clip, build_method({"_target_": "fwstab.smoothing.plain3d.Plain3D"}), out, opts)
    rot, img = _first_frame(out)
    assert rot == degrees
    assert img.shape == (H, W)  # the coded frame, not a rotated one
    assert _first_frame(out.with_name("o.sbs.mp4"))[0] == degrees
    ref = tmp_path / "ref.mp4"  # the untagged clip gives the same pixels: only the tag differs
    stabilize_source(base, build_method({"_target_": "fwstab.smoothing.plain3d.Plain3D"}), ref, opts)
    r0, img0 = _first_frame(ref)
    assert r0 == 0 and np.abs(img.astype(int) - img0.astype(int)).mean() < 1.0

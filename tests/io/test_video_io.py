"""Streaming video I/O (fwstab.io.video): write known frames, read them back with their timestamps."""

from __future__ import annotations

import os
import stat
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest

from _shared import shared_dir
from fwstab.errors import InputError
from fwstab.io.video import VideoWriter, iter_frames, iter_luma, probe_video

W, H = 32, 24


def pattern(i: int, w: int = W, h: int = H) -> np.ndarray:
    """Frame ``i``: smooth colour gradients plus a bright 8x8 block that walks with ``i`` (BGR uint8)."""
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack([(x * 255 // (w - 1)), (y * 255 // (h - 1)), np.full_like(x, (i * 37) % 200 + 20)], -1)
    img = img.astype(np.uint8)
    bx = (i * 3) % (w - 8)
    img[8:16, bx : bx + 8] = 250
    return img


def write_video(path: Path, n: int, fps=30, frames=None, **kw) -> list[np.ndarray]:
    frames = [pattern(i) for i in range(n)] if frames is None else frames
    with VideoWriter(path, frames[0].shape[1], frames[0].shape[0], fps, **kw) as w:
        for f in frames:
            w.write(f)
    return frames


def leftovers(folder: Path) -> list[str]:
    return sorted(p for p in os.listdir(folder) if ".tmp-" in p)


# ----------------------------------------------------------------------------- round trip
def test_write_read_frames_pts_and_content(tmp_path):
    p = tmp_path / "v.mp4"
    written = write_video(p, 15, fps=30)
    got = list(iter_frames(p))
    assert [i for i, _, _ in got] == list(range(15))
    pts = np.array([t for _, t, _ in got])
    assert np.abs(pts - np.arange(15) / 30).max() < 1e-6
    for (i, _, img), ref in zip(got, written, strict=True):
        assert img.shape == (H, W, 3) and img.dtype == np.uint8
        err = np.abs(img.astype(int) - ref.astype(int))
        assert err.mean() < 6.0, (i, err.mean())  # crf 18, 4:2:0 chroma of saturated gradients
        # each read frame is closest to the frame written at its index
        dists = [np.abs(img.astype(int) - r.astype(int)).mean() for r in written]
        assert int(np.argmin(dists)) == i


def test_gray_levels_exact_at_crf0(tmp_path):
    """BGR -> yuv420p -> BGR keeps gray levels exactly (swscale's default rounding turned BGR 255 into
    (250, 253, 251); the writer converts with accurate rounding)."""
    levels = [0, 16, 50, 100, 128, 200, 235, 255]
    frames = [np.full((H, W, 3), v, np.uint8) for v in levels]
    p = tmp_path / "g.mp4"
    write_video(p, len(levels), frames=frames, crf=0)
    for (_, _, img), v in zip(iter_frames(p), levels, strict=True):
        assert np.array_equal(img, np.full((H, W, 3), v, np.uint8)), (v, img.reshape(-1, 3).mean(0))


def test_rgb_and_gray_formats(tmp_path):
    p = tmp_path / "c.mp4"
    frame = np.zeros((H, W, 3), np.uint8)
    frame[..., 2] = 200  # red in BGR
    write_video(p, 3, frames=[frame] * 3, crf=0)
    _, _, bgr = next(iter_frames(p))
    _, _, rgb = next(iter_frames(p, fmt="rgb24"))
    _, _, gray = next(iter_frames(p, fmt="gray"))
    assert np.array_equal(rgb, bgr[..., ::-1])
    assert abs(int(bgr[..., 2].mean()) - 200) <= 2 and bgr[..., :2].max() <= 3
    assert gray.shape == (H, W) and gray.dtype == np.uint8
    assert abs(gray.mean() - 0.299 * 200) < 3  # BT.601 luma of pure red


def test_probe_video(tmp_path):
    p = tmp_path / "v.mp4"
    write_video(p, 12, fps=30)
    info = probe_video(p)
    assert (info.width, info.height, info.n_frames) == (W, H, 12)
    assert info.fps == Fraction(30) and isinstance(info.fps, Fraction)
    assert info.duration == pytest.approx(12 / 30, abs=1e-6)
    assert info.codec == "h264" and info.has_audio is False
    assert info.path == str(p)


def test_ntsc_rate_kept_exactly(tmp_path):
    p = tmp_path / "ntsc.mov"
    fps = Fraction(30000, 1001)
    write_video(p, 6, fps=fps)
    info = probe_video(p)
    assert info.fps == fps
    pts = [t for _, t, _ in iter_frames(p)]
    assert np.abs(np.array(pts) - np.arange(6) * 1001 / 30000).max() < 1e-6
    # a float 29.97... is snapped to 30000/1001 as well
    p2 = tmp_path / "ntsc2.mp4"
    write_video(p2, 3, fps=30000 / 1001)
    assert probe_video(p2).fps == fps


@pytest.mark.parametrize("name", ["v.mkv", "v.avi", "v.m4v"])
def test_other_containers(tmp_path, name):
    p = tmp_path / name
    write_video(p, 5, fps=25)
    info = probe_video(p)
    assert (info.width, info.height) == (W, H) and info.fps == 25
    assert len(list(iter_frames(p))) == 5


def test_iter_frames_start_stop(tmp_path):
    p = tmp_path / "v.mp4"
    written = write_video(p, 12, fps=24)
    got = list(iter_frames(p, start=3, stop=7))
    assert [i for i, _, _ in got] == [3, 4, 5, 6]
    assert [t for _, t, _ in got] == pytest.approx([3 / 24, 4 / 24, 5 / 24, 6 / 24], abs=1e-6)
    for i, _, img in got:
        assert np.abs(img.astype(int) - written[i].astype(int)).mean() < 6.0
    assert [i for i, _, _ in iter_frames(p, start=10)] == [10, 11]
    assert [i for i, _, _ in iter_frames(p, stop=2)] == [0, 1]
    assert [i for i, _, _ in iter_frames(p, start=9, stop=100)] == [9, 10, 11]
    assert list(iter_frames(p, start=12)) == []
    assert list(iter_frames(p, start=5, stop=5)) == []


def test_iter_frames_streams_lazily(tmp_path):
    p = tmp_path / "v.mp4"
    write_video(p, 8)
    it = iter_frames(p)
    i, _, img = next(it)
    assert i == 0 and img.shape == (H, W, 3)
    it.close()  # closing early releases the container without error


# --------------------------------------------------------------------------------- bad input
def test_missing_file(tmp_path):
    p = tmp_path / "nope.mp4"
    for fn in (probe_video, lambda q: list(iter_frames(q))):
        with pytest.raises(InputError, match=f"^{p}: video file not found"):
            fn(p)


def test_random_bytes_and_text(tmp_path):
    rng = np.random.default_rng(0)
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(rng.integers(0, 256, 20000, dtype=np.uint8).tobytes())
    text = tmp_path / "notes.mp4"
    text.write_text("this is not a video\n" * 50)
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    for p in (junk, text, empty):
        for fn in (probe_video, lambda q: list(iter_frames(q))):
            with pytest.raises(InputError) as ei:
                fn(p)
            assert str(ei.value).startswith(f"{p}: "), str(ei.value)
            assert "\n" not in str(ei.value)


def test_truncated_mp4(tmp_path):
    p = tmp_path / "v.mp4"
    rng = np.random.default_rng(0)
    write_video(p, 30, frames=[rng.integers(0, 256, (48, 64, 3), np.uint8) for _ in range(30)])
    data = p.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) // 2])  # moov at the end (the writer's layout): the index is gone
    for fn in (probe_video, lambda q: list(iter_frames(q))):
        with pytest.raises(InputError, match=f"^{cut}: not a readable video"):
            fn(cut)


def test_truncated_faststart_mp4_is_not_silently_short(tmp_path):
    """With the index at the front the file still opens; decoding must not quietly stop early."""
    p = tmp_path / "fs.mp4"
    c = av.open(str(p), "w", options={"movflags": "faststart"})
    s = c.add_stream("libx264", rate=30)
    s.width, s.height, s.pix_fmt = 64, 48, "yuv420p"
    rng = np.random.default_rng(1)
    for _ in range(30):
        img = rng.integers(0, 256, (48, 64, 3), np.uint8)
        for pkt in s.encode(av.VideoFrame.from_ndarray(img, format="bgr24")):
            c.mux(pkt)
    for pkt in s.encode():
        c.mux(pkt)
    c.close()
    assert len(list(iter_frames(p))) == 30
    data = p.read_bytes()
    cut = tmp_path / "fs_cut.mp4"
    cut.write_bytes(data[: int(len(data) * 0.7)])
    assert probe_video(cut).n_frames == 30  # the container still claims all of them
    with pytest.raises(InputError, match=f"^{cut}: .*truncated"):
        list(iter_frames(cut))
    # reading only the intact beginning is fine
    assert len(list(iter_frames(cut, stop=5))) == 5


def test_iter_luma_is_ffmpegs_gray_bit_for_bit_then_resized(tmp_path):
    """The luma plane read in place and range-mapped equals ``fmt="gray"`` exactly (limited-range H.264),
    resized with INTER_AREA as the flow code did before; ``stop`` and early closing work."""
    import threading

    import cv2

    p = tmp_path / "v.mp4"
    rng = np.random.default_rng(2)
    write_video(p, 12, frames=[rng.integers(0, 256, (48, 64, 3), np.uint8) for _ in range(12)])
    gray = [g for _, _, g in iter_frames(p, fmt="gray")]
    assert min(int(g.min()) for g in gray) < 16 or max(int(g.max()) for g in gray) > 235  # full range
    full = list(iter_luma(p))
    assert len(full) == 12 and all(np.array_equal(a, b) for a, b in zip(full, gray, strict=True))
    small = list(iter_luma(p, (32, 24), stop=5))
    assert len(small) == 5
    for a, b in zip(small, gray, strict=False):
        np.testing.assert_array_equal(a, cv2.resize(b, (32, 24), interpolation=cv2.INTER_AREA))
    before = threading.active_count()
    it = iter_luma(p, prefetch=2)
    next(it)
    it.close()  # the decoding thread ends with it
    assert threading.active_count() == before


def test_iter_luma_rgb_gray_is_resized_then_mapped_and_rgb_is_the_frame(tmp_path):
    """``iter_luma_rgb``: the gray frame is the luma plane resized, then range-mapped (within one level of
    ``iter_luma``'s map-then-resize); the RGB frame is ``fmt="rgb24"`` resized; one decoding thread and no
    deblocking both decode every frame (the deblocked and undeblocked gray agree to a few levels)."""
    import cv2

    from fwstab.io.video import _LIMITED_TO_FULL, iter_luma_rgb

    p = tmp_path / "v.mp4"
    rng = np.random.default_rng(4)
    base = cv2.resize(rng.integers(0, 256, (12, 16, 3), np.uint8), (64, 48), interpolation=cv2.INTER_CUBIC)
    write_video(p, 10, frames=[np.roll(base, k, axis=1) for k in range(10)])
    ref = list(iter_luma(p, (32, 24)))
    rgb = [f for _, _, f in iter_frames(p, fmt="rgb24")]
    luma = [f for _, _, f in iter_frames(p, fmt="yuv420p")]  # planar: the first 48 rows are Y
    got = list(iter_luma_rgb(p, (32, 24), (16, 12)))
    assert len(got) == 10
    for (g, c), r, full, y in zip(got, ref, rgb, luma, strict=True):
        assert g.shape == (24, 32) and c.shape == (12, 16, 3)
        want = cv2.LUT(cv2.resize(y[:48], (32, 24), interpolation=cv2.INTER_AREA), _LIMITED_TO_FULL)
        np.testing.assert_array_equal(g, want)
        assert np.abs(g.astype(int) - r).max() <= 1
        np.testing.assert_array_equal(c, cv2.resize(full, (16, 12), interpolation=cv2.INTER_AREA))
    fast = list(iter_luma_rgb(p, (32, 24), None, threads="SLICE", skip_loop_filter=True))
    assert len(fast) == 10 and all(c is None for _, c in fast)
    assert max(np.abs(a.astype(int) - b).mean() for (a, _), (b, _) in zip(fast, got, strict=True)) < 3.0


def test_iter_luma_reports_a_truncated_video_from_its_thread(tmp_path):
    p = tmp_path / "v.mp4"
    rng = np.random.default_rng(3)
    write_video(p, 30, frames=[rng.integers(0, 256, (48, 64, 3), np.uint8) for _ in range(30)])
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    with pytest.raises(InputError, match=f"^{cut}: not a readable video"):
        list(iter_luma(cut, (32, 24)))


def test_no_video_stream(tmp_path):
    p = tmp_path / "audio.m4a"
    c = av.open(str(p), "w", format="mp4")
    s = c.add_stream("aac", rate=8000)
    frame = av.AudioFrame.from_ndarray(np.zeros((1, 1024), np.float32), format="fltp", layout="mono")
    frame.sample_rate = 8000
    for pkt in s.encode(frame):
        c.mux(pkt)
    for pkt in s.encode():
        c.mux(pkt)
    c.close()
    with pytest.raises(InputError, match=f"^{p}: no video stream"):
        probe_video(p)


# ---------------------------------------------------------------------------------- writer
def test_writer_exception_leaves_nothing(tmp_path):
    p = tmp_path / "out.mp4"
    with pytest.raises(RuntimeError, match="boom"), VideoWriter(p, W, H, 30) as w:
        w.write(pattern(0))
        w.write(pattern(1))
        raise RuntimeError("boom")
    assert not p.exists() and os.listdir(tmp_path) == []
    with pytest.raises(RuntimeError), VideoWriter(p, W, H, 30):
        raise RuntimeError("before any frame")
    assert os.listdir(tmp_path) == []


def test_writer_keeps_previous_file_on_failure(tmp_path):
    p = tmp_path / "out.mp4"
    write_video(p, 4)
    before = p.read_bytes()
    with pytest.raises(RuntimeError), VideoWriter(p, W, H, 30) as w:
        w.write(pattern(0))
        raise RuntimeError("boom")
    assert p.read_bytes() == before and leftovers(tmp_path) == []


def test_writer_bad_arguments_leave_nothing(tmp_path):
    p = tmp_path / "out.mp4"
    with pytest.raises(ValueError, match="even width and height"):
        VideoWriter(p, 33, 24, 30)
    with pytest.raises(av.codec.codec.UnknownCodecError):
        VideoWriter(p, W, H, 30, codec="no-such-codec")
    assert os.listdir(tmp_path) == []
    with pytest.raises(ValueError, match="32x24"), VideoWriter(p, W, H, 30) as w:
        w.write(np.zeros((H, W + 2, 3), np.uint8))
    assert os.listdir(tmp_path) == []


def test_writer_zero_frames_is_an_error(tmp_path):
    p = tmp_path / "out.mp4"
    with pytest.raises(ValueError, match="no frames"), VideoWriter(p, W, H, 30):
        pass
    assert os.listdir(tmp_path) == []


def test_writer_overwrite_flag(tmp_path):
    p = tmp_path / "out.mp4"
    write_video(p, 3)
    with pytest.raises(InputError, match=f"^{p}: output exists"):
        VideoWriter(p, W, H, 30, overwrite=False)
    write_video(p, 5)  # overwrite=True is the default
    assert probe_video(p).n_frames == 5
    assert leftovers(tmp_path) == []


def test_writer_output_has_ordinary_permissions(tmp_path):
    """The temporary file becomes the output: it must not keep tempfile's owner-only 0600 mode."""
    p = tmp_path / "out.mp4"
    write_video(p, 2)
    ref = tmp_path / "ref.bin"
    ref.write_bytes(b"x")
    assert stat.S_IMODE(p.stat().st_mode) == stat.S_IMODE(ref.stat().st_mode)


def test_writer_creates_parent_folders_and_counts(tmp_path):
    p = tmp_path / "a" / "b" / "out.mp4"
    with VideoWriter(p, W, H, 30) as w:
        for i in range(3):
            w.write(pattern(i))
        assert w.frames == 3
        assert not p.exists()  # appears only after a clean close
    assert p.exists() and probe_video(p).n_frames == 3


# ------------------------------------------------------------------------------- a real file
def test_real_gopro_file():
    p = shared_dir("data", "real", "gopro-karma", "karma.mp4")
    info = probe_video(p)
    assert (info.width, info.height, info.n_frames) == (854, 480, 362)
    assert info.fps == Fraction(30000, 1001)
    assert info.has_audio
    got = list(iter_frames(p, stop=3))
    assert [i for i, _, _ in got] == [0, 1, 2]
    assert [t for _, t, _ in got] == pytest.approx([0.0, 1001 / 30000, 2002 / 30000], abs=1e-6)
    assert got[0][2].shape == (480, 854, 3)

"""Frame ranges decoded by seeking to keyframes: the same gray frames as the whole decode, bit for bit, and the
flow rotations over them the same as over the whole decode's frames."""

from __future__ import annotations

import numpy as np
import pytest

from _shared import reencode_with_keyframes
from fwstab.errors import InputError
from fwstab.io.video import iter_luma
from fwstab.io.video_ranges import iter_luma_ranges, merged_ranges, packet_index, window_starts
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.prepare import working_camera
from fwstab.motion.rotation import flow_rotations, ranged_flow_rotations
from fwstab.synth.generate import ClipSpec, VideoConfig

GOP = 12


@pytest.fixture(scope="module")
def video(synthetic_clip, tmp_path_factory):
    """A synthetic clip re-encoded with a keyframe every 12 frames and B-frames (display order != decode
    order), 90 frames."""
    clip = synthetic_clip(ClipSpec("sky", 3, VideoConfig(width=160, height=90, fps=30.0, duration_s=3.0)))
    out = tmp_path_factory.mktemp("ranges") / "gop12.mp4"
    reencode_with_keyframes(clip / "video.mp4", out, GOP, crf=18, bframes=2)
    return clip, out


def test_the_packet_index_finds_every_keyframe_without_decoding(video):
    _, path = video
    idx = packet_index(path)
    assert idx.n_frames == 90 and idx.pixels == 160 * 90
    assert idx.keyframes.tolist() == list(range(0, 90, GOP))
    assert (
        idx.keyframe_at_or_before(0) == 0
        and idx.keyframe_at_or_before(35) == 24
        and idx.keyframe_at_or_before(36) == 36
    )
    assert window_starts(idx, [3, 14, 20, 50]) == [0, 12, 48]  # moved back, duplicates dropped
    assert merged_ranges([(40, 50), (5, 10), (10, 12), (45, 60), (70, 70)]) == [(5, 12), (40, 60)]


@pytest.mark.parametrize(
    "ranges",
    [
        [(0, 10)],
        [(12, 30), (48, 61)],  # at keyframes: seeks
        [(13, 20), (22, 30), (85, 90)],  # inside GOPs, the second going on from the first
        [(60, 70), (5, 9), (8, 15)],  # unsorted, overlapping: merged
        [(88, 200)],  # past the end: cut
    ],
)
def test_ranged_decode_is_the_full_decode_bit_for_bit(video, ranges):
    _, path = video
    full = list(iter_luma(path, (80, 46)))
    got = list(iter_luma_ranges(path, ranges, (80, 46)))
    want = [i for a, b in merged_ranges(ranges) for i in range(a, min(b, 90))]
    assert [i for i, _ in got] == want
    for i, g in got:
        assert g.dtype == np.uint8 and np.array_equal(g, full[i]), i


def test_ranged_flow_rotations_are_the_full_decodes(video):
    clip, path = video
    from fwstab.data import Clip

    cam = working_camera(Clip.load(clip).camera, 160)
    full_rv, full_rows = flow_rotations(iter_luma(path, (cam.width, cam.height)), DISFlow(), cam)
    pair, rv, rows = ranged_flow_rotations(path, [(24, 40), (60, 75)], DISFlow(), cam, pair_stride=2)
    assert pair.tolist() == list(range(24, 39)) + list(range(60, 74))
    measured = (pair - np.where(pair < 60, 24, 60)) % 2 == 0  # every 2nd pair from each range's start
    assert np.isfinite(rv[measured]).all() and np.isnan(rv[~measured]).all() and np.isnan(rows[~measured]).all()
    np.testing.assert_array_equal(rv[measured], full_rv[pair[measured]])
    np.testing.assert_array_equal(rows[measured], full_rows[pair[measured]])
    assert ranged_flow_rotations(path, [(89, 120)], DISFlow(), cam)[0].size == 0  # one frame: no pair


def test_a_missing_or_unreadable_video_is_one_line(tmp_path):
    with pytest.raises(InputError, match="video file not found"):
        packet_index(tmp_path / "nope.mp4")
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"not a video at all")
    with pytest.raises(InputError, match=r"bad\.mp4"):
        list(iter_luma_ranges(bad, [(0, 3)]))

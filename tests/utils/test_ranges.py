from fwstab.utils.ranges import frame_ranges


def test_frame_ranges_joins_runs():
    assert frame_ranges([14, 10, 11, 12, 13, 200, 12]) == "10-14, 200"
    assert frame_ranges([]) == ""
    assert frame_ranges(range(0, 40, 2), limit=3) == "0, 2, 4, ... (+17 more frames)"

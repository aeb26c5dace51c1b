"""The adaptive zoom fed frame chunks (fwstab.warp.zoom_stream): the whole-path zoom bit for bit, 2W behind."""

from __future__ import annotations

import numpy as np
import pytest

from fwstab.geometry.camera import WALKSNAIL_AVATAR_PRO
from fwstab.geometry.rotations import qexp
from fwstab.warp.zoom import AdaptiveZoom
from fwstab.warp.zoom_stream import ZoomStream

CAM = WALKSNAIL_AVATAR_PRO.scaled(160, 90)


def _path(n: int, seed: int = 2):
    rng = np.random.default_rng(seed)
    qv = qexp(np.cumsum(0.003 * rng.standard_normal((n, 3)), axis=0))
    qr = np.stack(
        [
            qexp(np.cumsum(0.003 * rng.standard_normal((n, 3)), axis=0) + 0.01 * rng.standard_normal((n, 3)))
            for _ in range(5)
        ],
        axis=1,
    )
    return qv, qr


@pytest.mark.parametrize(("max_zoom", "smoothing_s"), [(3.0, 1.0), (1.02, 1.0), (3.0, 0.0)])
def test_the_stream_is_the_whole_path_zoom_bit_for_bit(max_zoom, smoothing_s):
    n = 150
    qv, qr = _path(n)
    ref, _, bad = AdaptiveZoom(max_zoom=max_zoom, smoothing_s=smoothing_s).solve(CAM, qv, qr, 160, 90, 30.0)
    assert smoothing_s == 0 or ref.std() > 1e-3  # the zoom moves: the test can fail
    rng = np.random.default_rng(0)
    for sizes in ([n], [1] * n, list(rng.integers(1, 50, 20))):
        zs = ZoomStream(AdaptiveZoom(max_zoom=max_zoom, smoothing_s=smoothing_s), CAM, 160, 90, 30.0)
        outs, i = [], 0
        for k in sizes:
            if i >= n:
                break
            got = zs.push(qv[i : i + k], qr[i : i + k])
            i = min(n, i + k)
            assert sum(len(o) for o in outs) + len(got) == max(0, i - zs.lookahead)  # 2W frames behind
            outs.append(got)
        outs.append(zs.finish())
        assert np.array_equal(np.concatenate(outs), ref)
        assert zs.infeasible == [int(j) for j in np.flatnonzero(bad)]
    assert (max_zoom < 2) == bool(bad.any())


def test_the_stream_stops_bisecting_frames_no_window_needs(monkeypatch):
    """Lazy bisection: far fewer frame evaluations than bisecting every frame, the same zooms."""
    import fwstab.warp.zoom_stream as zsm

    n = 400
    qv, qr = _path(n, seed=5)
    ref, _, _ = AdaptiveZoom().solve(CAM, qv, qr, 160, 90, 30.0)
    evaluated = []
    real = zsm.crop_inside

    def counting(camera, z, *a, **k):
        evaluated.append(len(z))
        return real(camera, z, *a, **k)

    monkeypatch.setattr(zsm, "crop_inside", counting)
    zs = ZoomStream(AdaptiveZoom(), CAM, 160, 90, 30.0)
    got = np.concatenate([zs.push(qv[i : i + 40], qr[i : i + 40]) for i in range(0, n, 40)] + [zs.finish()])
    assert np.array_equal(got, ref)
    exact = n * (zs._steps + 2)  # every frame through every step, plus the two bounds
    assert sum(evaluated) < 0.6 * exact

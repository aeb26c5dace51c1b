"""The rolling-shutter readout fitted from optical flow and the gyro: the synthetic clips'
10.01 ms recovered within 0.5 ms with the offset, a global-shutter-like flat cost reported as unclear, and
stabilize using the fit only when neither the log, the lens nor the user gives a readout."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fwstab.data import Clip
from fwstab.errors import InputError
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.prepare import working_camera
from fwstab.motion.readout import band_rotations, clip_band_rotations, estimate_readout
from fwstab.motion.sync import estimate_offset
from fwstab.synth.generate import ClipSpec, VideoConfig

torch.set_num_threads(1)
TRUE_RO = 0.01001


@pytest.fixture(scope="module")
def clip(synthetic_clip) -> Clip:
    spec = ClipSpec("open_space", 2, VideoConfig(width=320, height=180, fps=60.0, duration_s=3.0))
    return Clip.load(synthetic_clip(spec))


@pytest.fixture(scope="module")
def bands(clip):
    cam = working_camera(clip.camera, 320)
    return clip_band_rotations(clip.frames(fmt="gray"), DISFlow(), cam)


def test_readout_and_offset_recovered(clip, bands):
    assert clip.meta.readout == pytest.approx(TRUE_RO)
    brv, brows = bands
    imu, ft = clip.imu(), clip.frame_times().t_start
    k = len(brv)
    s = estimate_offset(imu, ft[:k], ft[1 : k + 1], np.nanmean(brv, axis=1))  # a sync that knows no readout
    res = estimate_readout(imu, ft, brv, brows, s.offset)
    assert abs(res.readout - TRUE_RO) < 0.5e-3, res
    assert res.interval[0] <= TRUE_RO <= res.interval[1] and res.confidence > 0.2
    # the offset the readout-blind sync found is off by about half a readout; the joint fit corrects it
    gt_offset = clip.gt().time_offset
    assert abs(res.offset - gt_offset) < abs(s.offset - gt_offset) + 1e-4
    assert abs(res.offset - gt_offset) < 1e-3


def test_bands_see_the_rows_they_rest_on(clip):
    """A global-shutter rotation of 0.01 rad about y: every band recovers it, each at its own rows."""
    from fwstab.geometry.quaternion import quat_exp, quat_to_matrix

    cam = working_camera(clip.camera, 320)
    ys, xs = np.mgrid[0 : cam.height, 0 : cam.width].astype(np.float64)
    p = torch.as_tensor(np.stack([xs.ravel(), ys.ravel()], -1))
    rot = np.array([0.0, 0.01, 0.0])
    R = quat_to_matrix(quat_exp(torch.as_tensor(rot)))
    q = cam.project(cam.unproject(p) @ R)  # r_b = R^T r_a (SPEC: the body rotation from a to b)
    flow = (q - p).numpy().T.reshape(2, cam.height, cam.width).astype(np.float32)
    rv, rows = band_rotations(cam, flow, bands=3)
    assert np.allclose(rv, rot, atol=2e-4), rv
    assert np.all(np.diff(rows[:, 0]) > 0.25) and np.all((rows > 0) & (rows < 1))


def test_a_flat_cost_is_unclear_not_wrong(clip, bands):
    brv, brows = bands
    imu = clip.imu()
    still = type(imu)(imu.t, np.zeros_like(imu.gyro), imu.accel)  # a gyro that never turns
    res = estimate_readout(still, clip.frame_times().t_start, np.zeros_like(brv), brows, 0.0)
    assert res.confidence < 0.05 and res.uncertainty > 3e-3
    with pytest.raises(InputError, match="at least 10 frame pairs"):
        estimate_readout(imu, clip.frame_times().t_start[:5], brv[:4], brows[:4], 0.0)

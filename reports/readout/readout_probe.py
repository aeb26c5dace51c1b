"""The readout fit on synthetic clips: ``python reports/readout/readout_probe.py data/synth-v5/clips/<clip> ...``.

Per clip: per-band flow rotations (3 bands, DIS at up to 320 px wide), a sync that assumes a global shutter,
then :func:`fwstab.motion.readout.estimate_readout`; prints the fit beside the clip's true readout."""

from __future__ import annotations

import os
import sys
import time

import numpy as np
import torch

from fwstab.data import Clip
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.prepare import working_camera
from fwstab.motion.readout import clip_band_rotations, estimate_readout, readout_summary
from fwstab.motion.sync import estimate_offset

torch.set_num_threads(1)
BANDS = int(os.environ.get("BANDS", "3"))
WIDTH = int(os.environ.get("WW", "320"))

for d in sys.argv[1:]:
    clip = Clip.load(d)
    cam = working_camera(clip.camera, WIDTH)
    t0 = time.time()
    brv, brows = clip_band_rotations(clip.frames(fmt="gray"), DISFlow(), cam, bands=BANDS)
    imu, ft = clip.imu(), clip.frame_times().t_start
    k = len(brv)
    s = estimate_offset(imu, ft[:k], ft[1 : k + 1], np.nanmean(brv, axis=1))  # no readout assumed
    r = estimate_readout(imu, ft, brv, brows, s.offset)
    print(
        f"{os.path.basename(d)} true ro {clip.meta.readout * 1e3:.2f} ms, {readout_summary(r)} {time.time() - t0:.1f}s"
    )

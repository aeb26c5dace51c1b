import sys, time, os, torch; torch.set_num_threads(1)
import numpy as np
from fwstab.data import Clip
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.prepare import working_camera
from fwstab.motion.readout import clip_band_rotations, estimate_readout, readout_summary
from fwstab.motion.sync import estimate_offset
import yaml
for d in sys.argv[1:]:
    clip = Clip.load(d)
    cam = working_camera(clip.camera, int(os.environ.get("WW","320")))
    t0 = time.time()
    brv, brows = clip_band_rotations(clip.frames(fmt="gray", stop=601), DISFlow(), cam, bands=int(__import__("os").environ.get("BANDS","3")))
    imu = clip.imu()
    ft = clip.frame_times().t_start
    k = len(brv)
    # whole-frame sync assuming a global shutter (readout unknown)
    mid = np.nanmean(brv, axis=1)
    s = estimate_offset(imu, ft[:k] + 0, ft[1:k+1] + 0, mid)
    r = estimate_readout(imu, ft, brv, brows, s.offset)
    gt = yaml.safe_load(open(f"{d}/gt/info.yaml")) if __import__('os').path.exists(f"{d}/gt/info.yaml") else {}
    print(d.split('/')[-1], f"true ro {clip.meta.readout*1e3:.2f} ms, true offset {gt.get('time_offset')}", readout_summary(r), f"{time.time()-t0:.1f}s")

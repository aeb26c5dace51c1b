"""``fwstab sync clip=<clip folder>``: estimate the IMU time offset (and optionally the IMU
orientation string) from optical flow; print it with its confidence and save a plot of gyro vs
flow-derived rates before/after alignment (see :mod:`fwstab.motion.sync`).

``readout=true`` also fits the rolling-shutter readout time with the offset (:mod:`fwstab.motion.readout`:
per-band flow rotations against the gyro), printed with its uncertainty and confidence.

``write_meta=true`` stores the result (offset, orientation, with ``readout=true`` the readout) in the clip's
``meta.yaml`` (rewritten atomically); nothing else of the clip is touched.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from hydra.utils import instantiate
from omegaconf import DictConfig

from fwstab.apps.hydra_app import hydra_app
from fwstab.data.cache import dataset_root_of
from fwstab.data.clip import Clip, read_imu_csv, write_meta
from fwstab.errors import InputError
from fwstab.io.atomic import atomic_file
from fwstab.io.safety import check_inside
from fwstab.motion.plots import sync_plot
from fwstab.motion.prepare import frame_pair_times, working_camera
from fwstab.motion.readout import ReadoutResult, clip_band_rotations, estimate_readout, readout_summary
from fwstab.motion.rotation import clip_flow_rotations
from fwstab.motion.sync import SyncResult, estimate_offset, estimate_orientation
from fwstab.utils.progress import progress_bar


def estimate_clip_readout(clip: Clip, imu, offset: float, flow, cam) -> ReadoutResult:
    """The readout fitted with the offset (:mod:`fwstab.motion.readout`), from per-band flow rotations."""
    with progress_bar(f"optical flow per row band ({clip.id})", clip.n_frames) as advance:
        brv, brows = clip_band_rotations(clip.gray_frames((cam.width, cam.height)), flow, cam, progress=advance)
    return estimate_readout(imu, clip.frame_times().t_start, brv, brows, offset)


def sync(cfg: DictConfig) -> SyncResult:
    clip = Clip.load(cfg.clip)
    if cfg.write_meta:  # before anything is computed or written: the meta.yaml to rewrite lies inside its dataset
        root = dataset_root_of(clip.dir)
        check_inside(clip.dir / "meta.yaml", root if root is not None else clip.dir, "the clip's meta.yaml")
    if not clip.has_imu:
        raise InputError(clip.imu_path, "the clip has no IMU log: nothing to synchronize")
    flow = instantiate(cfg.motion.flow)
    cam = working_camera(clip.camera, int(cfg.working_width))
    with progress_bar(f"optical flow for sync ({clip.id})", clip.n_frames) as advance:
        rotvec, rows = clip_flow_rotations(clip, flow, cam, int(cfg.rotation_step), advance)
    s_a, s_b = frame_pair_times(clip, rows)
    kw = dict(search=tuple(cfg.search_s), coarse_step=float(cfg.coarse_step_s))
    if cfg.orientations:
        raw = read_imu_csv(clip.imu_path)
        ranked = estimate_orientation(raw, s_a, s_b, rotvec, **kw)
        print("orientation  offset (ms)  confidence  residual (deg/pair)")
        for r in ranked[:5]:
            print(f"{r.orientation:>11}  {r.offset * 1e3:+11.3f}  {r.confidence:10.3f}  {r.rms_residual_deg:.4f}")
        best = ranked[0]
        imu = raw.oriented(best.orientation)
    else:
        imu = clip.imu()
        best = estimate_offset(imu, s_a, s_b, rotvec, orientation=clip.meta.imu_orientation, **kw)
    print(
        f"{clip.id}: offset {best.offset * 1e3:+.3f} ms (t_video = t_imu + offset), confidence "
        f"{best.confidence:.3f}, residual {best.rms_residual_deg:.4f} deg per frame pair, "
        f"orientation {best.orientation}, {best.n_pairs} frame pairs"
    )
    if cfg.plot:
        plot = Path(cfg.plot)
        sync_plot(plot, imu, s_a, s_b, rotvec, best, before=clip.meta.time_offset, title=f"sync: {clip.dir}")
        print(f"plot: {plot}")
    ro = None
    if cfg.readout:
        ro = estimate_clip_readout(clip, imu, best.offset, flow, cam)
        print(f"{clip.id}: {readout_summary(ro)} (meta.yaml: {clip.meta.readout * 1e3:.2f} ms)")
        best = replace(best, offset=ro.offset)
    if cfg.write_meta:
        meta = replace(clip.meta, time_offset=float(best.offset), imu_orientation=best.orientation)
        if ro is not None:
            meta = replace(meta, readout=float(ro.readout))
        with atomic_file(clip.dir / "meta.yaml") as tmp:
            write_meta(tmp, meta)
        print(f"updated {clip.dir / 'meta.yaml'}")
    return best


main = hydra_app("sync")(sync)

if __name__ == "__main__":
    main()

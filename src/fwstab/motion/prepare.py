"""Per-clip motion preparation and its cache (what training and stabilization read).

For each clip, streaming its frames once:

1. frames are decoded to grey from the luma plane at the working resolution (``working_width``, height by
   aspect) and, unless ``inference_only``, to small RGB frames (``frames_size``) for the photometric losses;
2. forward (and, for training, backward) optical flow between consecutive frames (the configured backend);
3. the camera rotation explaining each forward flow (:mod:`fwstab.motion.rotation`), on the pairs the sync
   rests on (every pair, or the sync window's: :func:`sync_span`), from DIS at ``sync_dis_preset`` (medium)
   when the configured flow is another;
4. gyro–video sync (:mod:`fwstab.motion.sync`) when the clip has an IMU, else "sync skipped", as soon as those
   pairs are in;
5. the gyro-predicted rotational flow (with the estimated offset) and foreground-motion removal, giving the
   foreground mask and the cleaned flow: it catches up on the pairs held back until the sync was known, then
   runs beside the flow, so the clip is decoded once.

Everything is written to ``<root>/cache/prepare-<key>/<clip id>/`` (the layout: :mod:`fwstab.data.cache`)
atomically (a temporary folder renamed at the end), where ``key`` hashes every parameter that changes the
output (backend and its parameters, foreground method, resolutions, sync settings, cache format version). A
clip is recomputed when its folder is missing or its source files (video, imu.csv, meta.yaml, frames.csv)
changed size or modification time.

Stored per clip (``N`` frames; fields at ``store_size`` = ``(h, w)``; flow in pixels of that size, float16)::

    flow_fwd.npy (N-1, 2, h, w)   flow_bwd.npy (N-1, 2, h, w)   flow_clean.npy (N-1, 2, h, w)
    fg_mask.npy (N-1, h, w) uint8 (foreground fraction x 255)   frames.npy (N, hf, wf, 3) uint8 RGB
    rotations.npz  rotvec (N-1, 3), row_a, row_b (fractions of the height), inliers, residual_deg
    sync.yaml      offset (t_video = t_imu + offset), confidence, ... or skipped: <reason>
    source.yaml    fingerprints of the inputs;  info.yaml  sizes, timings
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from fwstab.data.clip import Clip
from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel
from fwstab.io.atomic import atomic_dir, only_names
from fwstab.io.video import iter_luma_rgb
from fwstab.motion.rotation import rotation_from_flow
from fwstab.motion.sync import SyncResult, estimate_offset, estimate_orientation

CACHE_VERSION = 3  # 3: gray frames from the luma plane (FFmpeg's gray), was BGR -> gray


@dataclass(frozen=True)
class SyncConfig:
    enabled: bool = True
    search_s: tuple[float, float] = (-0.5, 0.5)
    coarse_step_s: float = 0.002
    orientations: bool = False  # also score the 24 proper orientation strings and keep the best
    min_confidence: float = 0.3  # below this the offset is reported but flagged unreliable


@dataclass(frozen=True)
class PrepareConfig:
    working_width: int = 320
    store_size: tuple[int, int] = (64, 112)  # (H, W) of the cached flow / mask fields
    frames_size: tuple[int, int] = (64, 112)  # (H, W) of the cached RGB frames
    rotation_step: int = 4  # pixel stride of the samples of the flow-rotation fit
    predicted_step: int = 8  # coarse grid of the gyro-predicted flow (upsampled)
    skip_loop_filter: bool = True  # decode without deblocking (io.video.iter_luma_rgb)
    # the sync pairs' rotations from OpenCV DIS at this preset (None: from the preparation's own flow)
    sync_dis_preset: str | None = "medium"
    sync: SyncConfig = field(default_factory=SyncConfig)


# What prepare_clip writes into a prepared clip folder: a folder holding anything else is not replaced.
PREPARED_FILES = frozenset(
    {"flow_fwd.npy", "flow_bwd.npy", "frames.npy", "flow_clean.npy", "fg_mask.npy", "rotations.npz"}
    | {"sync.yaml", "info.yaml", "source.yaml", ".work_fwd.npy", ".work_gray.npy"}
)


def working_camera(camera: CameraModel, width: int) -> CameraModel:
    """The clip's lens at the working width (even height, aspect kept)."""
    w = min(int(width), camera.width)
    h = max(2, int(round(camera.height * w / camera.width / 2)) * 2)
    return camera.scaled(w, h)


def cache_key(flow_backend: Any, foreground: Any, cfg: PrepareConfig) -> tuple[str, dict[str, Any]]:
    desc = {
        "version": CACHE_VERSION,
        "flow": flow_backend.cache_key(),
        "foreground": _describe(foreground),
        "prepare": _jsonable(asdict(cfg)),
    }
    h = hashlib.sha1(json.dumps(desc, sort_keys=True, default=str).encode()).hexdigest()[:12]
    return h, desc


def _describe(obj: Any) -> Any:
    if obj is None:
        return None
    if hasattr(obj, "cache_key"):
        return obj.cache_key()
    return repr(obj)


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def source_fingerprint(clip: Clip) -> dict[str, Any]:
    out = {}
    for name in (clip.meta.video, "imu.csv", "meta.yaml", "frames.csv"):
        p = clip.dir / name
        if p.exists():
            st = p.stat()
            out[name] = [st.st_size, st.st_mtime_ns]
    return out


def is_prepared(clip_out: Path, clip: Clip, for_training: bool = True) -> bool:
    """Whether ``clip_out`` holds this clip's preparation (its source fingerprint); ``for_training``: a
    complete one (not ``inference_only``)."""
    p = clip_out / "source.yaml"
    if not p.exists():
        return False
    try:
        same = yaml.safe_load(p.read_text()) == source_fingerprint(clip)
        return same and not (for_training and PreparedClip(clip_out).inference_only)
    except (yaml.YAMLError, OSError):
        return False


def resize_flow(flow: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``(2, H, W)`` -> ``(2, h, w)`` with values rescaled to the new pixel units (area averaging)."""
    _, H, W = flow.shape
    h, w = size
    u = cv2.resize(flow[0], (w, h), interpolation=cv2.INTER_AREA) * (w / W)
    v = cv2.resize(flow[1], (w, h), interpolation=cv2.INTER_AREA) * (h / H)
    return np.stack([u, v])


@dataclass
class PrepareResult:
    clip_id: str
    out_dir: Path
    n_frames: int
    sync: SyncResult | None
    sync_note: str
    seconds: float
    skipped: bool = False
    pairs: tuple[np.ndarray, ...] | None = None  # ``extra_pairs``': rotvec (M, 3), rows (M, 2), and per band


def frame_pair_times(clip: Clip, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Read-out times of the rows the flow rotations of the first ``len(rows)`` frame pairs rest on."""
    ft = clip.frame_times().t_start
    ro = clip.meta.readout
    k = len(rows)
    return ft[:k] + rows[:, 0] * ro, ft[1 : k + 1] + rows[:, 1] * ro


def run_sync(clip: Clip, rotvec: np.ndarray, rows: np.ndarray, cfg: SyncConfig) -> tuple[SyncResult | None, str]:
    """Sync a clip from its flow rotations; ``(None, reason)`` when it cannot run."""
    if not cfg.enabled:
        return None, "sync disabled"
    if not clip.has_imu:
        return None, "sync skipped: the clip has no IMU (imu.csv)"
    s_a, s_b = frame_pair_times(clip, rows)
    kw = dict(search=tuple(cfg.search_s), coarse_step=cfg.coarse_step_s)
    try:
        if cfg.orientations:
            from fwstab.data.clip import read_imu_csv

            res = estimate_orientation(read_imu_csv(clip.imu_path), s_a, s_b, rotvec, **kw)[0]
        else:
            res = estimate_offset(clip.imu(), s_a, s_b, rotvec, orientation=clip.meta.imu_orientation, **kw)
    except InputError as err:
        raise InputError(clip.imu_path, err.problem) from None
    note = "ok" if res.confidence >= cfg.min_confidence else f"low confidence ({res.confidence:.2f})"
    return res, note


def sync_span(clip: Clip, window_s: float | None, max_pairs: int | None) -> tuple[int, int]:
    """``(pairs, stride)``: the sync of an inference preparation rests on the first ``pairs`` frame pairs (those
    of the first ``window_s`` seconds; None: all), every ``stride``-th of them so that at most ~``max_pairs``
    are measured (None: every one), as the stabilize app's ``sync_window_s`` / ``sync_pairs`` do."""
    n = clip.n_frames
    frames = n
    if window_s is not None:
        ft = clip.frame_times().t_start
        frames = min(n, max(3, int(np.searchsorted(ft - ft[0], float(window_s), side="right"))))
    stride = 1 if max_pairs is None else max(1, math.ceil((frames - 1) / max(int(max_pairs), 1)))
    return frames - 1, stride


def prepare_clip(
    clip: Clip,
    out_dir: str | os.PathLike[str],
    flow_backend: Any,
    foreground: Callable[..., Any] | None,
    cfg: PrepareConfig,
    progress: Callable[[int], None] | None = None,
    overwrite: bool = True,
    inference_only: bool = False,
    sync_window_s: float | None = None,
    sync_pairs: int | None = None,
    extra_pairs: tuple[np.ndarray, int, int] | None = None,
) -> PrepareResult:
    """Compute and cache everything for one clip (see the module docstring). ``inference_only``: only what a
    trained network reads at inference (no backward flow, no stored frames: the training losses' inputs),
    marked so in ``info.yaml``; :func:`is_prepared` does not count such a folder as prepared for training.

    The sync rests on every frame pair unless ``sync_window_s`` / ``sync_pairs`` limit it (:func:`sync_span`);
    as soon as it is known, the foreground pass (which needs the offset for the gyro-predicted flow) catches up
    on the pairs so far and then runs beside the flow, so a limited sync lets one pass do everything.

    ``extra_pairs = (pairs, step, bands)``: these frame pairs' (first frames) rotations too (the sync's flow,
    ``step``, per band), for the whole-flight sync's windows (no decode of its own): ``PrepareResult.pairs``."""
    t_begin = time.perf_counter()
    out_dir = Path(out_dir)
    cam = working_camera(clip.camera, cfg.working_width)
    n = clip.n_frames
    if n < 3:
        raise InputError(clip.video_path, f"clip has {n} frame(s); need at least 3")
    n_sync, stride = sync_span(clip, sync_window_s, sync_pairs)
    sync_flow = _sync_flow(flow_backend, cfg.sync_dis_preset)
    hs, ws = cfg.store_size
    hf, wf = cfg.frames_size
    with atomic_dir(out_dir, overwrite=overwrite, replaceable=only_names(PREPARED_FILES, "source.yaml")) as tmp:
        mm = lambda name, shape, dt: np.lib.format.open_memmap(tmp / name, "w+", dt, shape)  # noqa: E731
        fwd = mm("flow_fwd.npy", (n - 1, 2, hs, ws), np.float16)
        bwd = None if inference_only else mm("flow_bwd.npy", (n - 1, 2, hs, ws), np.float16)
        frames = None if inference_only else mm("frames.npy", (n, hf, wf, 3), np.uint8)
        clean = mm("flow_clean.npy", (n - 1, 2, hs, ws), np.float16)
        fgm = mm("fg_mask.npy", (n - 1, hs, ws), np.uint8)
        # the pairs met before the sync is known wait here for the foreground pass
        work = mm(".work_fwd.npy", (n_sync, 2, cam.height, cam.width), np.float16)
        gray = mm(".work_gray.npy", (n_sync, cam.height, cam.width), np.uint8)
        rotvec = np.full((n - 1, 3), np.nan)
        rows = np.full((n - 1, 2), 0.5)
        inl, resid = np.zeros(n - 1), np.full(n - 1, np.nan)
        fg_pass, sync, note = None, None, ""
        extra: dict[int, Any] = {} if extra_pairs is None else dict.fromkeys(int(i) for i in extra_pairs[0])
        prev = None
        k = -1
        rgb_size = None if inference_only else (wf, hf)
        for k, (g, rgb) in enumerate(
            iter_luma_rgb(
                clip.video_path,
                (cam.width, cam.height),
                rgb_size,
                threads="SLICE",
                skip_loop_filter=cfg.skip_loop_filter,
            )
        ):
            if k >= n:
                raise InputError(clip.video_path, f"video has more frames than frame times ({n})")
            if frames is not None:
                frames[k] = rgb
            if prev is not None:
                i = k - 1
                f = flow_backend.compute(prev, g)
                fwd[i] = resize_flow(f, (hs, ws))
                if bwd is not None:
                    bwd[i] = resize_flow(flow_backend.compute(g, prev), (hs, ws))
                fs = None
                if i < n_sync and i % stride == 0:
                    fs = f if sync_flow is None else sync_flow.compute(prev, g)
                    both = i in extra and extra_pairs[1] == cfg.rotation_step  # its bands from the same fit
                    r = rotation_from_flow(cam, fs, step=cfg.rotation_step, bands=extra_pairs[2] if both else 0)
                    rotvec[i], inl[i], resid[i] = r.rotvec, r.inliers, r.residual_deg
                    rows[i] = (r.row_a / cam.height, r.row_b / cam.height)
                    if both:
                        extra[i] = (r.rotvec, rows[i].copy(), r.band_rotvec, r.band_rows)
                if i in extra and extra[i] is None:
                    fs = fs if fs is not None else (f if sync_flow is None else sync_flow.compute(prev, g))
                    r = rotation_from_flow(cam, fs, step=extra_pairs[1], bands=extra_pairs[2])
                    extra[i] = (r.rotvec, np.array([r.row_a, r.row_b]) / cam.height, r.band_rotvec, r.band_rows)
                if fg_pass is None:
                    work[i], gray[i] = f, prev
                    if i == n_sync - 1:  # the sync window is complete: sync, then catch up
                        sync, note = run_sync(clip, rotvec[:n_sync], rows[:n_sync], cfg.sync)
                        fg_pass = _ForegroundPass(clip, cam, sync, foreground, cfg, clean, fgm)
                        for j in range(n_sync):
                            fg_pass(j, np.asarray(work[j], dtype=np.float32), np.asarray(gray[j]))
                else:
                    fg_pass(i, f, prev)
            prev = g
            if progress is not None:
                progress(1)
        if k + 1 != n:
            raise InputError(clip.video_path, f"decoded {k + 1} frames but the clip has {n} frame times")
        for a in (fwd, bwd, frames, clean, fgm):
            if a is not None:
                a.flush()
        del fwd, bwd, frames, clean, fgm, work, gray
        (tmp / ".work_fwd.npy").unlink()
        (tmp / ".work_gray.npy").unlink()
        np.savez(
            tmp / "rotations.npz", rotvec=rotvec, row_a=rows[:, 0], row_b=rows[:, 1], inliers=inl, residual_deg=resid
        )
        sync_d: dict[str, Any] = {"status": note}
        if sync is not None:
            sync_d.update(
                offset=sync.offset,
                confidence=sync.confidence,
                rms_residual_deg=sync.rms_residual_deg,
                n_pairs=sync.n_pairs,
                orientation=sync.orientation,
            )
        (tmp / "sync.yaml").write_text(yaml.safe_dump(sync_d, sort_keys=False))
        seconds = time.perf_counter() - t_begin
        info = {
            "clip": clip.id,
            "n_frames": n,
            "working_size": [cam.height, cam.width],
            "store_size": [hs, ws],
            "frames_size": [hf, wf],
            "seconds": round(seconds, 3),
        }
        if inference_only:
            info["inference_only"] = True
        if n_sync < n - 1 or stride > 1:
            info["sync_pairs"] = {"first": n_sync, "stride": stride}
        (tmp / "info.yaml").write_text(yaml.safe_dump(info, sort_keys=False))
        (tmp / "source.yaml").write_text(yaml.safe_dump(source_fingerprint(clip)))
    got = None
    if extra_pairs is not None:
        nan = tuple(np.full(sh, np.nan) for sh in (3, 2, (extra_pairs[2], 3), (extra_pairs[2], 2)))
        per = [extra[int(i)] or nan for i in extra_pairs[0]]
        got = tuple(np.array([p[j] for p in per]).reshape(-1, *nan[j].shape) for j in range(4))
    return PrepareResult(clip.id, out_dir, n, sync, note, seconds, pairs=got)


def _sync_flow(flow_backend: Any, preset: str | None) -> Any:
    """The flow the sync pairs' rotations rest on: DIS at ``preset``, or None (the preparation's own flow,
    also when it is that DIS already). The sync is sensitive to it: on 20 validation flights DIS fast's offsets
    were 0.26 ms off on average against medium's 0.20, which cost every gyro path ~1 dB of attenuation
    (``docs/research/sync-and-flow-preset.md``)."""
    if preset is None:
        return None
    from fwstab.motion.flow.dis import DISFlow

    dis = DISFlow(preset=preset)
    key = getattr(flow_backend, "cache_key", None)
    return None if key is not None and key() == dis.cache_key() else dis


def sync_flow_key(flow_backend: Any, preset: str | None) -> Any:
    """The cache key of the flow the sync pairs' rotations rest on (:func:`_sync_flow`)."""
    return (_sync_flow(flow_backend, preset) or flow_backend).cache_key()


class _ForegroundPass:
    """The foreground step of :func:`prepare_clip` for one pair at a time, once the sync is known: the
    gyro-predicted flow of the pair, the foreground removal, the cleaned flow and mask stored at the store
    size. The predicted flow's coarse grids are made ``batch`` pairs at a time (the same values as one by one:
    :func:`~fwstab.motion.rotational_flow.rotational_flow` batches leading dims)."""

    def __init__(self, clip, cam, sync, foreground, cfg: PrepareConfig, clean, fgm, batch: int = 32) -> None:
        self.cam, self.foreground, self.cfg, self.clean, self.fgm = cam, foreground, cfg, clean, fgm
        self.rows = _predicted_rows(clip, cam, sync) if foreground is not None else None
        self.batch, self._coarse, self._first = int(batch), None, 0

    def _predicted(self, i: int) -> np.ndarray:
        if self._coarse is None or not self._first <= i < self._first + len(self._coarse):
            from fwstab.motion.rotational_flow import rotational_flow  # torch: only for a foreground pass

            j = min(i + self.batch, len(self.rows) - 1)
            self._coarse = rotational_flow(self.cam, self.rows[i:j], self.rows[i + 1 : j + 1], self.cfg.predicted_step)
            self._first = i
        size = (self.cam.width, self.cam.height)
        return np.stack([cv2.resize(c, size, interpolation=cv2.INTER_LINEAR) for c in self._coarse[i - self._first]])

    def __call__(self, i: int, f: np.ndarray, image: np.ndarray) -> None:
        hs, ws = self.cfg.store_size
        if self.foreground is None:
            mask, fc = np.zeros(f.shape[1:], bool), f
        else:
            pred = self._predicted(i) if self.rows is not None else None
            res = self.foreground(f, pred, image=image)
            mask, fc = res.mask, res.flow_clean
        self.clean[i] = resize_flow(fc, (hs, ws))
        m = cv2.resize(mask.astype(np.float32), (ws, hs), interpolation=cv2.INTER_AREA)
        self.fgm[i] = np.clip(m * 255, 0, 255)


def _predicted_rows(clip: Clip, cam: CameraModel, sync: SyncResult | None, n_rows: int = 9) -> np.ndarray | None:
    """Gyro orientation of ``n_rows`` rows per frame (offset from sync), or None without IMU/sync."""
    if sync is None:
        return None
    imu = clip.imu() if sync.orientation == clip.meta.imu_orientation else None
    if imu is None:
        from fwstab.data.clip import read_imu_csv

        imu = read_imu_csv(clip.imu_path).oriented(sync.orientation)
    from fwstab.imu.integrate import OrientationTrack

    track = OrientationTrack.from_imu(imu, sync.offset)
    ft = clip.frame_times()
    rows = np.linspace(0, cam.height - 1, n_rows)
    times = ft.t_start[:, None] + rows[None, :] / cam.height * clip.meta.readout
    return track.at(times, extrapolate=True)


@dataclass(frozen=True)
class PreparedClip:
    """Read access to a prepared clip (arrays are memory-mapped)."""

    dir: Path

    def array(self, name: str) -> np.ndarray:
        return np.load(self.dir / f"{name}.npy", mmap_mode="r")

    @property
    def flow_fwd(self) -> np.ndarray:
        return self.array("flow_fwd")

    @property
    def flow_bwd(self) -> np.ndarray:
        return self.array("flow_bwd")

    @property
    def flow_clean(self) -> np.ndarray:
        return self.array("flow_clean")

    @property
    def fg_mask(self) -> np.ndarray:
        return self.array("fg_mask")

    @property
    def frames(self) -> np.ndarray:
        return self.array("frames")

    def rotations(self) -> dict[str, np.ndarray]:
        with np.load(self.dir / "rotations.npz") as z:
            return {k: z[k] for k in z.files}

    def sync(self) -> dict[str, Any]:
        return yaml.safe_load((self.dir / "sync.yaml").read_text())

    @functools.cached_property
    def inference_only(self) -> bool:
        """Prepared for inference only (no backward flow, no frames: :func:`prepare_clip`)."""
        info = yaml.safe_load((self.dir / "info.yaml").read_text()) or {}
        return bool(info.get("inference_only", False))

"""``method=model``: the trained fusion network as a stabilization method.

The network sees, per frame interval, the (cleaned) optical flow and the IMU samples, and predicts the
correction ``Δ_t`` of the virtual camera relative to the real one (``v_t = r_t ⊗ Δ_t``). For a whole clip:

1. the clip is prepared with the motion settings stored in the checkpoint (flow backend, foreground removal,
   sizes), into the dataset's cache when the clip lives in a dataset (``<root>/clips/<id>``), else into a
   temporary folder; a preparation made during ``sync=auto``'s whole-flight sync also measures that sync's
   frame pairs on its gray frames (:meth:`Model.prepared_pairs`), so the clip is decoded once for both (a clock
   found moving is fitted again on the sync's own decode: :func:`fwstab.stabilize.autosync.whole_flight`;
   a video whose deblocking changes the frames, heavy compression, or whose frames the sync smooths, a noisy
   one, is synced on the sync's own decode: :data:`MAX_DECODE_GAP`, :func:`fwstab.motion.rotation.sync_sigma`);
2. the network runs on overlapping windows of the training length (stride half a window); each frame's
   correction is the weighted mean of the windows covering it (triangular weights, largest mid-window), so
   no frame depends on a window edge. A network with a prior (``model.prior``) predicts a residual on the
   prior path; it is turned into the correction relative to the real camera (``r^-1 ⊗ p ⊗ Δ``) before
   blending, so a zero residual reproduces the prior;
3. the last frame (no outgoing flow) reuses the correction of the one before.

The warp gets the real per-row orientations from the gyro (:meth:`~fwstab.methods.contract.PlanContext.real_path`)
and ``v = r ⊗ Δ`` per frame. With ``zoom_guard`` (the default) the plan carries the prior path as its fallback:
where the network's path would need more zoom than the prior's, the residual is scaled down there
(:func:`fwstab.stabilize.zoom_limit.guard_zoom`), so the network never costs field of view its prior keeps.

The windows carry the source's repaired and unrepaired spans (:attr:`~fwstab.data.source.Source.repaired_spans`)
for a network
that reads them (``model.inputs.repaired``). A network that corrects the real camera (``model.correction``) also
gives, per frame, ``c_t`` (blended over the windows as ``Δ``): the warp then maps from ``r_t ⊗ c_t`` (every row of
the frame corrected alike), the virtual camera is unchanged. ``residual`` scales the network's outputs (its
residual on the prior and ``c``) on the rotation's log: 0 is the prior alone (the network zeroed), 1 the model.
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from fwstab.config import build_component, to_dataclass
from fwstab.data.cache import dataset_root_of, prepared_clip_dir, prepared_dir
from fwstab.data.clip import Clip
from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_conj, quat_exp, quat_log, quat_mul
from fwstab.geometry.rotations import qconj, qmul
from fwstab.io.video import decode_gap
from fwstab.methods.contract import Method, PlanContext, WarpPlan
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.prepare import (
    PrepareConfig,
    PreparedClip,
    cache_key,
    is_prepared,
    prepare_clip,
    sync_flow_key,
    working_camera,
)
from fwstab.motion.rotation import sync_sigma
from fwstab.motion.sync import MIN_SYNC_CONFIDENCE
from fwstab.training.checkpoint import load_network
from fwstab.training.windows import ClipWindows, WindowConfig
from fwstab.weights import shipped_checkpoint

#: ``(sync_window_s, sync_pairs)`` of a temporary preparation's sync when the app gives none (its defaults)
INFERENCE_SYNC: tuple[float | None, int | None] = (10.0, 300)
#: windows stacked into one forward of the network
WINDOW_BATCH = 4


#: the whole-flight sync takes its pairs from the preparation's gray frames only while these differ from its own
#: (deblocked, the luma's range mapped before the resize) by at most this many gray levels (mean absolute, over
#: the first frames at the working size; :func:`~fwstab.io.video.decode_gap`): 0.3-0.8 on clean, blurred, dark or
#: hazy 640x360 video and 0.4 on 1080p, 1.6-3.2 under CRF 40, whose block edges the preparation's decode keeps
#: (their offsets there 0.1-0.5 ms worse, one confidence below the trust bar; docs/research/sync-accuracy.md)
MAX_DECODE_GAP = 1.0


def window_weights(T: int) -> np.ndarray:
    """The blend's weight of each of a window's ``T`` steps (triangular, largest mid-window; step 2 above)."""
    x = (np.arange(T) + 0.5) / T
    return np.maximum(1e-3, 1.0 - np.abs(2 * x - 1))


class Model(Method):
    """Virtual camera from a trained checkpoint (``fwstab.train``'s ``checkpoints/last.ckpt``); without one,
    the shipped weights (:func:`fwstab.weights.shipped_checkpoint`)."""

    uses_imu = True
    batch = WINDOW_BATCH
    pairs: tuple[np.ndarray, np.ndarray] | None = None  # the last preparation's extra pairs (prepared_pairs)

    def __init__(
        self, checkpoint: str | None = None, device: str = "cpu", zoom_guard: bool = True, residual: float = 1.0
    ) -> None:
        self.checkpoint = Path(checkpoint) if checkpoint else shipped_checkpoint()
        self.zoom_guard = bool(zoom_guard)
        if not 0.0 <= float(residual) <= 1.0:
            raise InputError(None, f"method.residual must be in [0, 1] (0: the prior alone), got {residual}")
        self.residual = float(residual)
        self.net, self.cfg = load_network(self.checkpoint)
        self.device = torch.device(device)
        self.net.to(self.device)
        self._done: dict[tuple[str, str], PreparedClip] = {}  # clips prepared by this object (temporary ones too)

    # ------------------------------------------------------------------------------------------ preparing
    def _prepared(
        self, clip: Clip, progress=None, sync: tuple[float | None, int | None] | None = None, pairs=None
    ) -> PreparedClip:
        """The clip's preparation with the checkpoint's motion settings. ``sync = (sync_window_s, sync_pairs)``
        for a temporary (inference) preparation: what its sync rests on (default: the stabilize app's
        defaults, :data:`INFERENCE_SYNC`); a dataset's clip gets the complete preparation, synced on every
        pair. ``pairs = (first frames, step, bands, cam)``: a temporary preparation made now also measures these
        pairs' rotations when its sync's flow is DIS ``medium`` at ``cam`` (the whole-flight sync's) and its gray
        frames are the sync's (within :data:`MAX_DECODE_GAP`, not smoothed: :func:`~fwstab.motion.rotation.
        sync_sigma`), kept in ``self.pairs`` (else None there)."""
        self.pairs = None
        m = self.cfg.get("motion")
        if not isinstance(m, dict) or not all(k in m for k in ("flow", "foreground", "prepare")):
            raise InputError(self.checkpoint, "not a fwstab checkpoint (no motion flow / foreground / prepare)")
        # the checkpoint's components are data: only fwstab.motion classes, plain arguments (never instantiate)
        flow = build_component(m["flow"], ("fwstab.motion",), "motion.flow", self.checkpoint)
        fg = build_component(m["foreground"], ("fwstab.motion",), "motion.foreground", self.checkpoint)
        pcfg = to_dataclass(PrepareConfig, m["prepare"], "checkpoint motion.prepare")
        key, _ = cache_key(flow, fg, pcfg)
        # a log repaired or moved onto the video clock in memory is this run's: its preparation (sync, the
        # gyro-predicted flow of the foreground pass) never goes into the dataset's cache, where training and
        # later runs read it against imu.csv
        memo = (str(clip.dir), key, id(clip.imu()) if clip.imu_derived else None)
        done = self._done.get(memo)
        if done is not None and is_prepared(done.dir, clip, for_training=False):
            return done
        root = None if clip.imu_derived else dataset_root_of(clip.dir)
        window, n_pairs = INFERENCE_SYNC if sync is None else sync
        if root is not None:  # the dataset's cache, shared with training: complete
            d, inference = prepared_clip_dir(prepared_dir(root, key), clip.id), False
            window = n_pairs = None
        else:  # a temporary folder: only what the network reads (no backward flow, no frames)
            if self.scratch is not None:  # the run's own folder beside its output
                name = clip.id if not clip.imu_derived else f"{clip.id}-{len(self._done)}"  # one per log
                d, inference = Path(self.scratch) / "model" / name, True
            else:
                self._tmp = tempfile.TemporaryDirectory(prefix="fwstab-model-")
                d, inference = Path(self._tmp.name) / clip.id, True
        if pairs is not None:  # another flow, size or frames than the whole-flight sync's: it decodes on its own
            same = repr(working_camera(clip.camera, pcfg.working_width)) == repr(pairs[3])
            same = same and sync_flow_key(flow, pcfg.sync_dis_preset) == DISFlow().cache_key()
            pairs = pairs if same else None
        if not is_prepared(d, clip, for_training=not inference):
            if pairs is not None:  # the sync's frames: smoothed on a noisy video (the gap not decoded), deblocked
                size = (pairs[3].width, pairs[3].height)
                same = sync_sigma(clip.video_path, size) == 0
                same = same and decode_gap(clip.video_path, size, pcfg.skip_loop_filter) <= MAX_DECODE_GAP
                pairs = pairs[:3] if same else None
            got = prepare_clip(
                clip,
                d,
                flow,
                fg,
                pcfg,
                progress,
                inference_only=inference,
                sync_window_s=window,
                sync_pairs=n_pairs,
                extra_pairs=pairs,
            )
            self.pairs = got.pairs
        self._done[memo] = PreparedClip(d)
        return self._done[memo]

    prepares_clip = True

    def prepared_sync(
        self, source, progress=None, window_s: float | None = 10.0, max_pairs: int | None = 300
    ) -> tuple[float, float] | None:
        """The preparation's sync (the offset the network's inputs use), preparing the clip now; ``window_s``,
        ``max_pairs``: the app's ``sync_window_s``, ``sync_pairs`` (a dataset's clip: every pair)."""
        clip = source.clip
        s = self._prepared(clip, progress, (window_s, max_pairs)).sync() or {}
        if "offset" not in s or s.get("orientation", clip.meta.imu_orientation) != clip.meta.imu_orientation:
            return None
        return float(s["offset"]), float(s.get("confidence", 0.0))

    def prepared_pairs(self, source, pairs: np.ndarray, step: int, cam, bands: int = 1, progress=None):
        """The flow rotations ``(rotvec, rows, band_rotvec, band_rows)`` of the frame pairs ``pairs`` (first
        frames) fitted at ``step`` (and in ``bands`` bands of rows) from DIS ``medium`` at ``cam``'s size on the
        gray frames of the preparation made now (the network's own, with :data:`INFERENCE_SYNC`), so that the
        whole-flight sync decodes no frame of its own; None when the clip is prepared already, the
        preparation's sync flow or working size is another, or its frames are not the sync's
        (:func:`~fwstab.io.video.decode_gap`, :func:`~fwstab.motion.rotation.sync_sigma`)."""
        self._prepared(source.clip, progress, None, (np.asarray(pairs, dtype=np.int64), int(step), int(bands), cam))
        return self.pairs

    # ------------------------------------------------------------------------------------- corrections
    def clip_windows(
        self, clip: Clip, progress=None, repaired_spans=(), unrepaired_spans=(), offset: float | None = None
    ) -> ClipWindows:
        """The clip's windows as the network was trained on them (the checkpoint's window config; the length
        capped at the clip's ``n - 1`` intervals), prepared (flow, foreground) first when needed;
        ``repaired_spans``, ``unrepaired_spans``: the video-clock spans whose gyro was repaired, or could not be
        vouched for (the windows' ``repaired``); ``offset``: the IMU offset the windows read the log with (None:
        the preparation's sync; :class:`~fwstab.training.windows.ClipWindows`)."""
        prep = self._prepared(clip, progress)
        wcfg = to_dataclass(WindowConfig, self.cfg["window"], "checkpoint window")
        wcfg = replace(wcfg, length=min(wcfg.length, clip.n_frames - 1))
        return ClipWindows(clip, prep, wcfg, repaired_spans, unrepaired_spans, offset)

    def corrections(self, clip: Clip, progress=None, windows: ClipWindows | None = None) -> np.ndarray:
        """``Δ (N, 4)`` per frame of ``clip`` (float64); ``windows``: its :meth:`clip_windows`, when the caller
        already has them."""
        return self.outputs(clip, progress, windows)[0]

    @torch.no_grad()
    def outputs(self, clip: Clip, progress=None, windows: ClipWindows | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(Δ, c)``, each ``(N, 4)`` per frame of ``clip`` (float64): the virtual camera relative to the real
        one, and the real camera's correction (the identity without ``model.correction``), both scaled by
        ``residual``."""
        cw = windows if windows is not None else self.clip_windows(clip, progress)
        n, T = clip.n_frames, cw.cfg.length
        starts = list(range(0, n - T, max(1, T // 2)))
        if starts[-1] != n - 1 - T:
            starts.append(n - 1 - T)
        acc, acc_c = np.zeros((n - 1, 4)), np.zeros((n - 1, 4))
        wsum = np.zeros(n - 1)
        w = window_weights(T)
        ref = np.array([1.0, 0.0, 0.0, 0.0])
        for k in range(0, len(starts), self.batch):  # a batch of windows per forward
            group = starts[k : k + self.batch]
            d, c = self._batch(cw, group, T)
            d = np.where((d @ ref)[..., None] < 0, -d, d)
            c = np.where((c @ ref)[..., None] < 0, -c, c)
            for j, s in enumerate(group):
                acc[s : s + T] += w[:, None] * d[j]
                acc_c[s : s + T] += w[:, None] * c[j]
                wsum[s : s + T] += w
        delta, corr = acc / wsum[:, None], acc_c / wsum[:, None]
        delta /= np.linalg.norm(delta, axis=1, keepdims=True)
        corr /= np.linalg.norm(corr, axis=1, keepdims=True)
        last = self._last_correction(cw, delta[-1])[None]
        return np.concatenate([delta, last], axis=0), np.concatenate([corr, corr[-1:]], axis=0)

    def _batch(self, cw: ClipWindows, starts: list[int], T: int) -> tuple[np.ndarray, np.ndarray]:
        """``(Δ, c)`` of the windows at ``starts``, each ``(B, T, 4)`` float64, in one forward of the network."""
        bs = [cw.window(s) for s in starts]
        dev = self.device
        stack = lambda key, cut=None: torch.stack([b[key][:cut] for b in bs]).to(dev)  # noqa: E731
        r, p = stack("r", T), stack("prior", T)
        bank = stack("bank", T) if "bank" in bs[0] else None
        d, c = self.net.outputs(stack("flow"), stack("imu"), r, p, bank, stack("repaired"), stack("vision"))
        if self.residual != 1.0:
            d, c = quat_exp(self.residual * quat_log(d)), quat_exp(self.residual * quat_log(c))
        d = quat_mul(quat_conj(r), quat_mul(self.net.base(r, p), d))
        return d.double().cpu().numpy(), c.double().cpu().numpy()

    def _last_correction(self, cw: ClipWindows, prev: np.ndarray) -> np.ndarray:
        """The last frame has no network output (a window's last step needs the flow to the next frame). It
        keeps the previous frame's residual on the base path: on the prior, ``p_{n-1} ⊗ (p_{n-2}^-1 ⊗ r_{n-2}
        ⊗ Δ_{n-2})``; without one, the virtual camera holds still (``v_{n-1} = v_{n-2}``). Reusing ``Δ_{n-2}``
        on ``r_{n-1}`` instead would let the last real step's shake through whole (one frame of tens of deg/s,
        enough to dominate a clip's RMS jitter)."""
        q = cw.q_rows[:, cw.cfg.rows // 2]
        v_prev = qmul(q[-2], prev)
        if self.net.prior == "none":
            v_last = v_prev
        else:
            v_last = qmul(cw.q_prior[-1], qmul(qconj(cw.q_prior[-2]), v_prev))
        d = qmul(qconj(q[-1]), v_last)
        return d if d[0] >= 0 else -d

    def smooth_with(self, clip: Clip, q_real: np.ndarray, frames: tuple[int, int]) -> np.ndarray:
        a, b = frames
        return qmul(q_real, self.corrections(clip)[a:b])

    def plan(self, ctx: PlanContext) -> WarpPlan:
        """``v = r ⊗ Δ`` (the windows read the log at the source's offset); with ``zoom_guard`` and a prior, the
        prior path (``r ⊗ r_w^-1 ⊗ p``, the network's residual zeroed) as the plan's fallback
        (:func:`fwstab.stabilize.zoom_limit.guard_zoom`)."""
        real, clip, (a, b) = ctx.real_path(), ctx.source.clip, ctx.frames
        # the network reads the log at the offset the real path uses (the run's sync or the given time_offset),
        # not its preparation's own estimate, unless that sync ran and was not trusted (the offset kept is no
        # estimate); a log on the video clock (meta.clock) as it is
        src = ctx.source
        trusted = src.sync_confidence is None or src.sync_confidence >= MIN_SYNC_CONFIDENCE
        offset = float(src.time_offset) if clip.meta.clock is None and trusted else None
        cw = self.clip_windows(clip, ctx.progress, src.repaired_spans, src.unrepaired_spans, offset)
        delta, corr = self.outputs(clip, windows=cw)
        q_v = qmul(real.q_mid, delta[a:b])
        fallback = None
        if self.zoom_guard and self.net.prior != "none":
            fallback = qmul(real.q_mid, qmul(qconj(cw.q_rows[:, cw.cfg.rows // 2]), cw.q_prior)[a:b])
        q_mid, q_rows = real.q_mid, real.q_rows
        if self.net.correction:  # the warp maps from the corrected real camera
            c = corr[a:b]
            q_mid, q_rows = qmul(q_mid, c), qmul(q_rows, np.broadcast_to(c[:, None], q_rows.shape))
        intended = ctx.intended(real.t, q_mid)
        return WarpPlan(real.t, q_v, q_rows, q_mid, q_v, intended, q_fallback=fallback)

"""Training windows: fixed-length sequences of frames with their flow, IMU, real and (synthetic) true paths.

A window of ``T`` steps starting at frame ``s`` holds, for each step ``t`` (frame ``s + t``):

- ``flow``: ``(T, 2, h, w)`` the (cleaned, or raw for the no-foreground-removal ablation) optical flow from
  frame ``t`` to ``t + 1`` at the cache's store size, in pixels of that size; ``flow_bwd`` the backward flow;
  ``fg_mask`` ``(T, h, w)`` in [0, 1] (these two and ``frames`` only from a complete preparation: an
  ``inference_only`` one has what the network reads, not the losses' inputs);
- ``imu``: ``(T, K, 6)`` gyro (rad/s) and accelerometer (m/s^2) resampled at ``K`` evenly spaced instants of
  the interval between the middle rows of frames ``t`` and ``t + 1`` (camera axes, video clock after the
  cached sync offset, or as the clip's ``meta.clock`` mapped it);
- ``q_rows``: ``(T + 1, R, 4)`` the real camera (gyro-integrated) at ``R`` rows top to bottom for frames
  ``s .. s + T``; ``r``: ``(T + 1, 4)`` at the middle row. Both are expressed relative to the window's first
  middle-row orientation (``r[0]`` is the identity), so absolute heading never reaches the network or losses;
- ``frames``: ``(T, 3, hf, wf)`` float RGB in [0, 1] at the cache's frame size;
- synthetic clips also carry ``q_intended`` ``(T + 1, 4)`` (the ground truth's intended path, same reference
  but in the ground-truth world, not the gyro's) and ``has_gt = 1``;
- synthetic clips also carry ``q_target`` ``(T + 1, 4)``: the intended path mapped into the gyro world,
  ``r_t ⊗ q_true_t^-1 ⊗ q_int_t`` (same reference), the virtual camera of a perfect stabilizer (what the
  ground-truth metrics compare the effective camera with); the validation jitter / attenuation / deviation,
  the validation trajectory figure and the supervised ``gt_jitter`` loss use it (``r`` without ground truth);
- ``prior``: ``(T + 1, 4)`` a classical virtual path (same reference) computed once on the *whole clip's*
  middle-row real path (``WindowConfig.prior``: ``plain3d`` = forward + backward slerp smoothing with
  ``prior_tau``, ``gyroflow`` = the Gyroflow default smoother, ``causal`` = the fixed-lag smoother with
  ``prior_tau`` and ``prior_lookahead`` frames, ``lowpass`` = the zero-phase Butterworth low-pass with
  ``prior_cutoff_hz``); with ``prior = "none"`` it equals ``r``. The network can
  predict a residual on top of it (``model.prior``). Whole clip: the prior of frame ``t`` depends on frames
  beyond the window, as the classical smoothers' output does (offline, except ``causal``: frames ``..t+L``);
- ``bank`` (with ``WindowConfig.bank``): ``(T + 1, K, 4)`` K more classical paths of other time constants
  (plain3d, or causal with the causal prior) or cutoffs (``"lowpass:<Hz>"`` members), same reference;
- ``repaired``: ``(T, 2)`` per step the fraction of its interval (``mid_t[t] .. mid_t[t + 1]``) inside the
  video-clock spans whose gyro the repair rebuilt from the video, and inside the fault spans it could not vouch
  for (its estimate kept) (``repaired_spans``, ``unrepaired_spans``: at inference the stabilize run's
  :attr:`~fwstab.data.source.Source.repaired_spans` / ``unrepaired_spans``, in training the datamodule's own
  repair); zeros where the log had no fault;
- ``vision``: ``(T, 4)`` per step the preparation's flow rotation of the pair (DIS at the sync's preset, the
  rows it rests on: ``rotations.npz``) minus the gyro's rotation between those rows (rotation vectors, as a rate
  in rad/s), and 1 where the pair was measured (0 and zeros where not): what the video says the gyro missed;
- synthetic clips also carry ``q_true`` ``(T + 1, 4)``: the true camera at the middle rows relative to its own
  first frame (the ground-truth world); the supervised ``gt_real`` loss compares the corrected real path with it.

``imu`` is scaled for the network by the module, not here. The window needs frames ``s .. s + T`` (the flow
of the last step reaches frame ``s + T``). Windows are built from a prepared clip
(:class:`~fwstab.motion.prepare.PreparedClip`), hence they live above ``motion``, here; the model method
uses the same windows for inference.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import yaml

from fwstab.data.clip import Clip
from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel
from fwstab.geometry.quaternion import quat_conj, quat_log, quat_mul
from fwstab.imu.integrate import OrientationTrack
from fwstab.models.network import PRIORS  # one list of the classical paths a prior can be
from fwstab.motion.prepare import PreparedClip


@dataclass(frozen=True)
class WindowConfig:
    length: int = 32  # T
    stride: int = 16
    imu_samples: int = 16  # K per frame interval
    rows: int = 9  # R (odd: the middle one is the frame's middle row)
    use_clean_flow: bool = True  # False: raw flow (ablation "no_fg_removal")
    prior: str = "none"  # none | plain3d | gyroflow | causal | lowpass: the classical path the windows carry
    prior_tau: float = 0.25  # s, plain3d's / causal's time constant
    prior_cutoff_hz: float | str = 0.75  # Hz, lowpass's cutoff, or "auto" (chosen per clip)
    prior_lookahead: int = 3  # frames, causal's look-ahead (the online setting)
    bank: tuple[float | str, ...] = ()  # the extra classical paths (``bank``), see :func:`bank_member`: a
    # number is a time constant (s) of plain3d, or of causal (same look-ahead) when the prior is causal; a
    # negative number (offline only) the gyroflow_default path; "lowpass:<Hz>" (offline only) the low-pass


def bank_member(entry: float | str, online: bool) -> tuple[str, float]:
    """``(prior name, parameter)`` of one ``bank`` entry: a number ``τ >= 0`` is plain3d (``causal`` when
    ``online``) with that time constant, a negative number the gyroflow path, ``"lowpass:<Hz>"`` the low-pass
    with that cutoff. Raises ``ValueError`` naming the entry otherwise."""
    if isinstance(entry, str) and entry.startswith("lowpass:"):
        try:
            hz = float(entry.split(":", 1)[1])
        except ValueError:
            hz = float("nan")
        if not hz > 0:
            raise ValueError(f"window.bank: {entry!r} needs a positive cutoff in Hz, e.g. 'lowpass:0.75'")
        kind: tuple[str, float] = ("lowpass", hz)
    elif isinstance(entry, (int, float)) and not isinstance(entry, bool):
        kind = ("gyroflow", 0.0) if float(entry) < 0 else ("causal" if online else "plain3d", float(entry))
    else:
        raise ValueError(f"window.bank: {entry!r} is neither a time constant (s) nor 'lowpass:<Hz>'")
    if online and kind[0] != "causal":
        raise ValueError(f"window.bank: {entry!r} (the {kind[0]} path) needs an offline prior")
    return kind


def prior_path(name: str, t, q, tau: float = 0.25, lookahead: int = 3, cutoff_hz: float = 0.75):
    """The classical virtual path ``(N, 4)`` of ``name`` for the per-frame real path ``(t, q)`` (numpy,
    float64; ``none``: ``q`` itself; ``causal``: the fixed-lag smoother with ``lookahead`` frames;
    ``lowpass``: the zero-phase low-pass with ``cutoff_hz``)."""
    if name not in PRIORS:
        raise ValueError(f"unknown prior {name!r} (known: {PRIORS})")
    if name == "none":
        return np.asarray(q, dtype=np.float64)
    from fwstab.geometry.rotations import sign_continuous

    if name == "plain3d":
        from fwstab.smoothing.plain3d import Plain3D

        out = Plain3D(tau).smooth(t, q)
    elif name == "causal":
        from fwstab.smoothing.causal import Causal

        out = Causal(tau, lookahead).smooth(t, q)
    elif name == "lowpass":
        from fwstab.smoothing.lowpass import LowPass

        out = LowPass(cutoff_hz).smooth(t, q)
    else:
        from fwstab.smoothing.gyroflow_default import GyroflowDefault

        out = GyroflowDefault().smooth(t, q)
    # as_path made the input sign-continuous: keep the prior on the input's own hemisphere per frame
    out = sign_continuous(out)
    flip = np.einsum("ij,ij->i", out, np.asarray(q, dtype=np.float64)) < 0
    out[flip] *= -1.0
    return out


class ClipWindows:
    """Per-clip arrays computed once (orientations, IMU resampling); windows are views into them."""

    def __init__(
        self,
        clip: Clip,
        prepared: PreparedClip,
        cfg: WindowConfig,
        repaired_spans: tuple[tuple[float, float], ...] = (),
        unrepaired_spans: tuple[tuple[float, float], ...] = (),
        offset: float | None = None,
    ) -> None:
        """``offset``: the IMU time offset to read ``clip``'s log with (``t_video = t_imu + offset``, the clip's
        orientation), e.g. the one ``fwstab stabilize`` synced; None: the preparation's sync (as training reads
        a dataset's clips), or the log as it is when ``meta.clock`` put it on the video clock."""
        if cfg.rows % 2 == 0:
            raise ValueError("WindowConfig.rows must be odd (the middle row is the frame's reference)")
        self.clip, self.prep, self.cfg = clip, prepared, cfg
        n = clip.n_frames
        self.n = n
        # a clip whose IMU a whole-flight sync moved onto the video clock (``meta.clock``) is read as it is: the
        # preparation's sync may be a single offset of the raw log (a dataset's cache), which would apply twice
        sync = prepared.sync() if clip.meta.clock is None and offset is None else None
        if offset is None:
            offset = float(sync.get("offset", clip.meta.time_offset)) if sync else clip.meta.time_offset
        orientation = sync.get("orientation", clip.meta.imu_orientation) if sync else clip.meta.imu_orientation
        if not clip.has_imu:
            raise InputError(clip.imu_path, "training needs the IMU (imu.csv)")
        imu = clip.imu() if orientation == clip.meta.imu_orientation else _reoriented(clip, orientation)
        ft = clip.frame_times().t_start
        ro = clip.meta.readout
        H = clip.camera.height
        rows = np.linspace(0, H - 1, cfg.rows)
        row_t = ft[:, None] + rows[None, :] / H * ro
        track = OrientationTrack.from_imu(imu.padded_to(row_t.min() - offset, row_t.max() - offset), offset)
        self.q_rows = track.at(row_t).astype(np.float64)  # (N, R, 4)
        mid_t = row_t[:, cfg.rows // 2]
        self.mid_t = mid_t  # (N,) s, the frames' middle-row times (the real path's sample times)
        self.fps = float(1.0 / np.median(np.diff(ft)))
        # IMU resampled inside each interval [mid_t[i], mid_t[i+1]]
        k = cfg.imu_samples
        frac = (np.arange(k) + 0.5) / k
        ts = mid_t[:-1, None] + (mid_t[1:] - mid_t[:-1])[:, None] * frac[None, :]  # (N-1, K)
        acc = imu.accel if imu.accel is not None else np.zeros_like(imu.gyro)
        t_imu = imu.t + offset
        sig = np.concatenate([imu.gyro, acc], axis=1)
        self.imu = np.stack([np.interp(ts, t_imu, sig[:, j]) for j in range(6)], axis=-1).astype(np.float32)
        self.vision = _vision_residual(clip, prepared, track, self.fps)  # (N-1, 4)
        cover = [interval_coverage(mid_t, spans) for spans in (repaired_spans, unrepaired_spans)]
        self.repaired = np.stack(cover, axis=1).astype(np.float32)  # (N-1, 2)
        self.q_int = self.q_target = self.q_true = None
        if clip.has_gt:
            gt = clip.gt()
            self.q_int = gt.intended_track().at(mid_t, extrapolate=True)
            q_true = gt.true_track().at(mid_t, extrapolate=True)
            self.q_true = q_true
            q_mid = torch.as_tensor(self.q_rows[:, cfg.rows // 2])
            self.q_target = quat_mul(q_mid, quat_mul(quat_conj(torch.as_tensor(q_true)), torch.as_tensor(self.q_int)))
            self.q_target = self.q_target.numpy()
        q_mid = self.q_rows[:, cfg.rows // 2]
        self.q_prior = prior_path(cfg.prior, mid_t, q_mid, cfg.prior_tau, cfg.prior_lookahead, cfg.prior_cutoff_hz)
        members = [bank_member(e, online=cfg.prior == "causal") for e in cfg.bank]  # online prior: online bank
        self.q_bank = (
            np.stack(
                [prior_path(k, mid_t, q_mid, tau=v, lookahead=cfg.prior_lookahead, cutoff_hz=v) for k, v in members],
                axis=1,
            )
            if cfg.bank
            else None
        )  # (N, K, 4)
        self.starts = list(range(0, max(n - cfg.length - 1, 0) + 1, cfg.stride)) if n > cfg.length else []

    def window(self, s: int) -> dict[str, torch.Tensor]:
        T = self.cfg.length
        p = self.prep
        flow_src = p.flow_clean if self.cfg.use_clean_flow else p.flow_fwd
        ref = torch.as_tensor(self.q_rows[s, self.cfg.rows // 2])
        inv = quat_conj(ref)
        q_rows = quat_mul(inv, torch.as_tensor(self.q_rows[s : s + T + 1]))
        out = {
            "flow": torch.from_numpy(np.asarray(flow_src[s : s + T], dtype=np.float32)),
            "imu": torch.from_numpy(self.imu[s : s + T]),
            "repaired": torch.from_numpy(self.repaired[s : s + T]),
            "vision": torch.from_numpy(self.vision[s : s + T]),
            "q_rows": q_rows.float(),
            "r": q_rows[:, self.cfg.rows // 2].float(),
            "prior": quat_mul(inv, torch.as_tensor(self.q_prior[s : s + T + 1])).float(),
            "has_gt": torch.tensor(float(self.q_int is not None)),
            "fps": torch.tensor(self.fps, dtype=torch.float32),
        }
        if not p.inference_only:  # the training losses' inputs
            out["flow_bwd"] = torch.from_numpy(np.asarray(p.flow_bwd[s : s + T], dtype=np.float32))
            out["fg_mask"] = torch.from_numpy(np.asarray(p.fg_mask[s : s + T], dtype=np.float32) / 255.0)
            out["frames"] = torch.from_numpy(np.array(p.frames[s : s + T])).permute(0, 3, 1, 2).float() / 255.0
        if self.q_bank is not None:
            out["bank"] = quat_mul(inv, torch.as_tensor(self.q_bank[s : s + T + 1])).float()
        if self.q_int is not None:
            out["q_intended"] = quat_mul(inv, torch.as_tensor(self.q_int[s : s + T + 1])).float()
            out["q_target"] = quat_mul(inv, torch.as_tensor(self.q_target[s : s + T + 1])).float()
            qt = torch.as_tensor(self.q_true[s : s + T + 1])
            out["q_true"] = quat_mul(quat_conj(qt[0]), qt).float()
        else:
            out["q_intended"] = out["r"].clone()
            out["q_target"] = out["r"].clone()
            out["q_true"] = out["r"].clone()
        return out


def _vision_residual(clip: Clip, prep: PreparedClip, track: OrientationTrack, fps: float) -> np.ndarray:
    """``(N - 1, 4)`` float32: per frame pair, (flow rotation - gyro rotation) x ``fps`` (rad/s) between the rows
    the flow fit rests on, and whether the pair was measured (the window's ``vision``)."""
    from fwstab.motion.prepare import frame_pair_times

    rot = prep.rotations()
    rv = np.asarray(rot["rotvec"], dtype=np.float64)
    s_a, s_b = frame_pair_times(clip, np.stack([rot["row_a"], rot["row_b"]], axis=1))
    qa, qb = (torch.as_tensor(track.at(s, extrapolate=True)) for s in (s_a, s_b))
    gyro = quat_log(quat_mul(quat_conj(qa), qb)).numpy()
    ok = np.isfinite(rv).all(axis=1)
    res = np.where(ok[:, None], np.nan_to_num(rv) - gyro, 0.0) * fps
    return np.concatenate([res, ok[:, None]], axis=1).astype(np.float32)


def interval_coverage(t: np.ndarray, spans) -> np.ndarray:
    """``(N - 1,)`` in [0, 1]: the fraction of each interval ``[t[i], t[i + 1]]`` covered by the union of the
    ``spans`` ``[(t0, t1), ...]`` (same clock; overlapping spans count once)."""
    t = np.asarray(t, dtype=np.float64)
    out = np.zeros(max(len(t) - 1, 0))
    if not len(spans) or len(t) < 2:
        return out
    merged: list[list[float]] = []
    for a, b in sorted((float(a), float(b)) for a, b in spans):
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    lo, hi = t[:-1], t[1:]
    for a, b in merged:
        out += np.clip(np.minimum(hi, b) - np.maximum(lo, a), 0.0, None)
    return np.clip(out / np.maximum(hi - lo, 1e-12), 0.0, 1.0)


def _reoriented(clip: Clip, orientation: str):
    from fwstab.data.clip import read_imu_csv

    return read_imu_csv(clip.imu_path).oriented(orientation)


class WindowDataset(torch.utils.data.Dataset):
    """All windows of a list of prepared clips."""

    def __init__(self, clips: list[ClipWindows]) -> None:
        self.clips = clips
        self.index = [(ci, s) for ci, c in enumerate(clips) for s in c.starts]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        ci, s = self.index[i]
        return self.clips[ci].window(s)


def shared_camera(clips: list[Clip], size: tuple[int, int], where: Path) -> CameraModel:
    """The lens common to all clips at ``size`` = (h, w); clips with different lenses are refused."""
    cams = {c.camera.scaled(size[1], size[0]) for c in clips}
    if len(cams) != 1:
        raise InputError(where, f"clips use {len(cams)} different camera models; train on one camera at a time")
    return cams.pop()


def read_prepare_info(prep_dir: Path) -> dict:
    return yaml.safe_load((prep_dir / "info.yaml").read_text())

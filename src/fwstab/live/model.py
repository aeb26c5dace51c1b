"""The online network as a live path (``fwstab live method=model``): each frame's virtual camera from the trained
network, ``L`` frames after it arrived, computed as ``method=model`` computes it offline.

Per frame ``k``, as it arrives (:meth:`ModelPath.see`, then :meth:`ModelPath.push`):

1. its gray image at the network's working size and the flow of the pair it closes (``k - 1 -> k``), cleaned of
   foreground motion against the gyro-predicted rotational flow, at the store size: as the inference
   preparation (:func:`fwstab.motion.prepare.prepare_clip`) computes it, with the checkpoint's flow backend,
   foreground removal and sizes (:class:`LiveFlow`);
2. the IMU of that interval resampled from the live track (gyro and accelerometer,
   :meth:`~fwstab.live.track.LiveTrack.samples`), and the step's encoder features (each step encoded once);
3. the classical prior and bank (the fixed-lag causal smoothers of the checkpoint's window config) fed the
   frame's real camera: final ``P`` frames behind (``window.prior_lookahead``), provisional since
   (:meth:`~fwstab.smoothing.causal.CausalStream.peek`: as if the path ended now);
4. frame ``e = k - L`` is made final: each window the offline method blends at ``e`` (``T`` steps starting at a
   multiple of ``T / 2``) is re-run over its steps up to ``e + A`` (``A``: the network's own look-ahead in
   steps, head plus attention; a causal network's output at ``e`` depends on no later step, so this bounded
   re-run gives the window's own output there, with the newest prior values), blended with the offline
   triangular weights, and ``v_e = r_e ⊗ Δ_e`` (``Δ = r_w^-1 ⊗ p_w ⊗ δ`` as :class:`~fwstab.methods.model.Model`).
   ``path=adaptive`` keeps the crop inside the source at the fixed zoom: by default (:func:`model_path`) the
   path passes through a :class:`~fwstab.live.crop.CropKeeper` (no added latency: the same ``L``);
   ``crop=clamp``: ``clamp``, the output pulled toward the real camera the least amount that fits (the adaptive
   path's output pull, :class:`~fwstab.live.path.CropBudget`). ``path=plain``: such frames are only counted.

**Latency and exactness.** The network's flow / IMU look-ahead is ``A + 1`` frames (3 for the online variant:
its step ``e + 2`` is the flow ``e + 2 -> e + 3``), the prior at ``e`` needs ``P`` (3). Its path inputs at the
steps ``e + 1 .. e + A`` hold the prior there, final only ``A + P`` frames after ``e`` (5): with ``L`` between
the two, those values are the provisional ones; with ``L = A + P`` every input is final and the path equals
offline ``method=model`` (``warp/zoom=fixed``, the same offset) up to float rounding, except near the end of
the stream: offline, the windows covering the last ``3 T / 2`` frames depend on where the clip ends (one more
window ends there), which a live stream learns when it ends (the frames still pending then get it).

**Cost per frame.** The windows' head inputs are kept (:mod:`fwstab.live.model_rows`: each frame computes the
fusion row of the newest step and the path features of the steps whose prior is still provisional; the LSTM
is stepped), the prior and bank streams step together (:func:`~fwstab.smoothing.causal.push_many`), and the
pair's flow and encoders run in a worker thread while this one predicts the pair's rotational flow and does
the frame's work that needs no newer step: the same values (tested), less of the frame's time spent after its
arrival (``docs/research/live-model-speed.md``).

:func:`online_problem` says why a network cannot run this way (a bidirectional LSTM, attention over the whole
window, a Gaussian output smoothing, a whole-clip prior, the vision input or the real-camera correction).
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import torch

from fwstab.config import to_dataclass
from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel
from fwstab.geometry.quaternion import quat_conj, quat_exp, quat_log, quat_mul
from fwstab.geometry.rotations import SignCarry, qconj, qmul
from fwstab.live.crop import CropKeeper, KeptPath
from fwstab.live.model_flow import LiveFlow, SerialPool
from fwstab.live.model_rows import StepWindows
from fwstab.live.path import CropBudget, LivePath, PathCounts, _toward
from fwstab.live.track import LiveTrack
from fwstab.methods.model import window_weights
from fwstab.models.fusion import CrossAttentionFusion
from fwstab.models.heads import LstmHead, causal_smooth
from fwstab.models.network import StabNet
from fwstab.smoothing.causal import Causal, peek_many, push_many
from fwstab.training.windows import WindowConfig, bank_member

_ID = np.array([1.0, 0.0, 0.0, 0.0])


def network_lookahead(net: StabNet) -> int:
    """``A``: the steps beyond step ``t`` the network's output at ``t`` reads (head plus attention)."""
    head = net.head
    a = int(getattr(head, "lookahead", 0) or 0)
    att = getattr(getattr(net.fusion, "v_from_i", None), "lookahead", None)
    return a + (int(att) if att is not None else 0)


def online_problem(net: StabNet) -> str | None:
    """Why ``net`` cannot run causally frame by frame (None: it can)."""
    head, fusion = net.head, net.fusion
    if isinstance(head, LstmHead) and head.lstm.bidirectional:
        why = "a bidirectional LSTM head"
    elif isinstance(fusion, CrossAttentionFusion) and fusion.v_from_i.lookahead is None:
        why = "attention over the whole window"
    elif head.out.smooth is not causal_smooth and head.out.smooth_sigma > 0:
        why = "a two-sided (Gaussian) output smoothing"
    elif net.prior not in ("none", "causal"):
        why = f"the whole-clip {net.prior} prior"
    elif net.vision_input or net.correction:
        return "the network reads the flow-fitted rotations or corrects the real camera: not available live"
    else:
        return None
    return f"an offline network ({why}): live needs an online one (+variant=online; the shipped online weights)"


class ModelPath(LivePath):
    """The network's virtual cameras frame by frame (module docstring). ``net``, ``cfg``: a loaded checkpoint
    (:func:`~fwstab.training.checkpoint.load_network`); ``lookahead``: ``L`` frames (``None``: the smallest,
    ``max(A + 1, P)``); ``residual``: as ``method.residual``. Memory holds the frames the windows still read.
    ``reads_video``: the loop warps its frames in a thread of their own (:mod:`fwstab.live.run`); ``worker=False``:
    the pair's flow and encoders run in the calling thread, after the frame's other work."""

    reads_video = True

    def __init__(
        self,
        net: StabNet,
        cfg: dict[str, Any],
        camera: CameraModel,
        readout: float,
        lookahead: int | None = None,
        budget: CropBudget | None = None,
        clamp: bool = True,
        residual: float = 1.0,
        where: Any = None,
        worker: bool = True,
    ) -> None:
        problem = online_problem(net)
        if problem is not None:
            raise InputError(where, problem)
        self.net, self.budget, self.clamp, self.residual = net, budget, bool(clamp), float(residual)
        wcfg = to_dataclass(WindowConfig, cfg["window"], "checkpoint window")
        self.T, self.K = int(wcfg.length), int(wcfg.imu_samples)
        self.A = network_lookahead(net)
        self.P = int(wcfg.prior_lookahead) if net.prior == "causal" else 0
        self.min_lookahead = max(self.A + 1, self.P)
        self.exact_lookahead = max(self.A + 1, self.A + self.P if net.real_path or net.bank else self.P)
        L = self.min_lookahead if lookahead is None else int(lookahead)
        if not self.min_lookahead <= L <= self.exact_lookahead:
            raise InputError(
                where,
                f"model_lookahead must be in [{self.min_lookahead}, {self.exact_lookahead}] for this network "
                f"(its flow / IMU and prior look-ahead; {self.exact_lookahead}: every input final), got {L}",
            )
        self.lookahead = L
        self.flow = LiveFlow(cfg, camera, readout, where)
        members = [bank_member(e, online=True) for e in wcfg.bank] if net.bank else []
        taus = [float(wcfg.prior_tau)] + [v for _, v in members] if net.prior == "causal" else []
        self._streams = [Causal(x, int(wcfg.prior_lookahead)).stream() for x in taus]
        self.counts = PathCounts()
        # per frame from global index ``_base`` on: time, mid-row and sampled real cameras, the step's encoder
        # features (frame k's step: the pair k -> k + 1), each stream's final values
        self._base = 0
        self._n = 0
        self._t: list[float] = []
        self._q: list[np.ndarray] = []
        self._rows: list[np.ndarray] = []
        self._fv: list[torch.Tensor] = []
        self._fi: list[torch.Tensor] = []
        self._final: list[list[np.ndarray]] = [[] for _ in taus]
        self._delta: dict[int, np.ndarray] = {}
        self._seen: tuple[Any, float, LiveTrack, float] | None = None
        self._prev: tuple[np.ndarray, np.ndarray | None] | None = None  # last gray image, its 9 rows' cameras
        self._t0: float | None = None
        self._emitted = 0
        self._signs = SignCarry()
        self._peeked: list[np.ndarray] | None = None
        # the LSTM head stepped per window (:meth:`_window_at`): its state and last outputs
        head = net.head
        fusion_causal = getattr(getattr(net.fusion, "v_from_i", None), "lookahead", 0) == 0
        stack = isinstance(head, LstmHead) and (not head.lookahead or head.lookahead_mode == "stack")
        self._stepped = stack and fusion_causal
        tau = float(head.out.smooth_sigma)
        self._smooth_steps = max(1, int(math.ceil(4.0 * tau))) + 1 if tau > 0 else 1
        self._lstm: dict[int, tuple[int, Any, list[torch.Tensor]]] = {}
        self._steps = StepWindows(self) if self._stepped else None  # the windows' kept head inputs
        self._job: Any = None  # the next pair's flow, started by :meth:`see`
        self._pool: Any = None if worker else SerialPool()  # the flow and encoders' thread (:meth:`_encode_start`)

    # ------------------------------------------------------------------------------------------ inputs
    def see(self, frame: Any, t_start: float, track: LiveTrack, offset: float) -> None:
        """The next frame's image and start time, the live track and the offset in use (before :meth:`push`; the
        track is read at the push). Its gray image and flow start in the worker thread at once."""
        self._seen = (frame, float(t_start), track, float(offset))
        if self._prev is not None and self._prev[0] is not None:  # (a frame seen again: its flow anew)
            if self._pool is None:
                self._pool = ThreadPoolExecutor(1, thread_name_prefix="fwstab-live-flow")
            self._job = self._pool.submit(self._flow_job, frame, self._prev[0])

    def _encode_start(self, t_mid: float) -> tuple | None:
        """The frame being pushed closes the previous frame's step. Its gray image and the pair's flow (OpenCV,
        which releases the GIL) are computed in the worker thread (from :meth:`see` on) while this one predicts
        the pair's rotational flow and goes on with the frame (:meth:`push`); :meth:`_encode_end` cleans the flow
        and encodes it with the IMU of the interval."""
        if self._seen is None:
            raise RuntimeError("ModelPath.push needs see() of the frame first")
        frame, t_start, track, offset = self._seen
        self._seen = None
        if self._t0 is None:
            self._t0 = t_start
        rows = track.at(self.flow.row_times(t_start), offset) if self.flow.predict else None
        if self._prev is None:
            self._prev = (self.flow.gray(frame), rows)
            return None
        early = t_start - self._t0 <= self.flow.window_s
        t_a = self._t[-1]
        imu = track.samples(t_a + (t_mid - t_a) * ((np.arange(self.K) + 0.5) / self.K), offset)
        a, rows_a = self._prev
        self._prev = (None, rows)
        job, self._job = self._job, None  # started by see()
        return job, a, self.flow.predicted(rows_a, rows), early, imu

    def _flow_job(self, frame: Any, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = self.flow.gray(frame)
        return g, self.flow.flow.compute(a, g)

    def _encode_end(self, started: tuple | None) -> None:
        if started is None:
            return
        job, a, pred, early, imu = started
        g, f = job.result()
        self._prev = (g, self._prev[1])
        flow = self.flow.stored(f, a, pred, early)
        with torch.no_grad():
            f_v, f_i = self.net.encode(torch.from_numpy(flow)[None, None], torch.from_numpy(imu)[None, None])
            f_v, f_i = f_v[0, 0], f_i[0, 0]
            if self._steps is not None:
                self._steps.step(f_v, f_i)
        self._fv.append(f_v)
        self._fi.append(f_i)

    def _priors(self, a: int, b: int) -> list[np.ndarray]:
        """Per stream, its values at frames ``a .. b - 1``: final where they are, else provisional
        (:meth:`~fwstab.smoothing.causal.CausalStream.peek`, once per frame); on the real camera's hemisphere, as
        the windows' prior (:func:`~fwstab.training.windows.prior_path`)."""
        out = []
        q = np.asarray(self._q[a - self._base : b - self._base])
        if self._peeked is None:
            self._peeked = peek_many(self._streams)
        for peek, fin in zip(self._peeked, self._final, strict=True):
            first = self._base + len(fin)  # the first frame without a final value
            vals = fin[a - self._base : b - self._base]
            if b > first:
                vals = vals + list(peek[max(a, first) - first : b - first])
            v = np.asarray(vals)
            out.append(np.where(np.einsum("ij,ij->i", v, q)[:, None] < 0, -v, v))
        return out

    def _prior_rows(self, ts: list[int]) -> np.ndarray:
        """``(len(ts), streams, 4)``: :meth:`_priors` at the frames ``ts``."""
        if self._peeked is None:
            self._peeked = peek_many(self._streams)
        q = np.stack([self._q[t - self._base] for t in ts])
        out = np.empty((len(ts), len(self._streams), 4))
        for j, (peek, fin) in enumerate(zip(self._peeked, self._final, strict=True)):
            first = self._base + len(fin)
            v = np.stack([fin[t - self._base] if t < first else peek[t - first] for t in ts])
            out[:, j] = np.where(np.einsum("ij,ij->i", v, q)[:, None] < 0, -v, v)
        return out

    def _inputs(self, s: int, last: int) -> tuple[torch.Tensor, ...]:
        """Window ``s``'s tensors at its steps ``s .. last``, as :meth:`ClipWindows.window` makes them: ``r``,
        ``prior``, ``bank`` relative to the window's first real camera (float32; None where the network has
        none), the encoders' features ``f_v``, ``f_i``."""
        i0, i1 = s - self._base, last + 1 - self._base
        q_abs = torch.as_tensor(np.asarray(self._q[i0:i1]))
        inv = quat_conj(q_abs[0])
        r = quat_mul(inv, q_abs).float()[None]
        p = bank = None
        if self._streams:
            rel = quat_mul(inv, torch.as_tensor(np.stack(self._priors(s, last + 1), axis=1))).float()[None]
            p = rel[:, :, 0] if self.net.prior != "none" else None
            bank = rel[:, :, 1:] if self.net.bank else None
        return r, p, bank, torch.stack(self._fv[i0:i1])[None], torch.stack(self._fi[i0:i1])[None]

    def _correction(self, d: torch.Tensor, r: torch.Tensor, p: torch.Tensor | None) -> np.ndarray:
        """The network's ``δ`` as the correction relative to the real camera (``r^-1 ⊗ p ⊗ δ``, float64)."""
        if self.residual != 1.0:
            d = quat_exp(self.residual * quat_log(d))
        d = quat_mul(quat_conj(r), quat_mul(self.net.base(r, p), d))[0].double().numpy()
        return np.where((d @ _ID)[:, None] < 0, -d, d)

    # ------------------------------------------------------------------------------------------ windows
    def _window(self, s: int, last: int) -> np.ndarray:
        """``d (m, 4)``: window ``s``'s corrections at its steps ``s .. last``, the network run over them alone."""
        r, p, bank, f_v, f_i = self._inputs(s, last)
        with torch.no_grad():
            d, _ = self.net.decode(f_v, f_i, r, p, bank)
        return self._correction(d, r, p)

    def _window_at(self, s: int, e: int) -> np.ndarray:
        """Window ``s``'s correction at step ``e`` while the stream goes on. The LSTM head is stepped: its state
        after the last step whose inputs are all final is kept per window, the steps since (whose stacked inputs
        hold provisional prior values) are run from it; the output smoothing reads the last steps' outputs. The
        same values as :meth:`_window` up to rounding; other heads are re-run (:meth:`_window`). A stepped head
        runs :class:`~fwstab.live.model_rows.StepWindows` instead (the rows kept; tested against this)."""
        head, T = self.net.head, self.T
        last = min(e + self.A, s + T - 1)
        if not self._stepped:
            return self._window(s, last)[e - s]
        r, p, bank, f_v, f_i = self._inputs(s, last)
        Lh = int(head.lookahead)
        fin = self._n - 1 - self.P  # the newest frame with final prior values
        upto = e if s + T - 1 <= fin else min(e, fin - Lh)  # the last step whose stacked inputs are all final
        done, hc, outs = self._lstm.get(s, (s - 1, None, []))
        keep = self._smooth_steps
        with torch.no_grad():
            x, offsets = self.net.head_inputs(f_v, f_i, r, p, bank)
            S = head.stacked(x) if Lh else x
            if upto > done:
                o, hc = head.lstm(S[:, done + 1 - s : upto + 1 - s], hc)
                outs, done = (outs + list(o.unbind(1)))[-keep:], upto
                self._lstm[s] = (done, hc, outs)
            seq = outs
            if e > done:
                seq = outs + list(head.lstm(S[:, done + 1 - s : e + 1 - s], hc)[0].unbind(1))
            y = head.out(torch.stack(seq[-keep:], dim=1))[:, -1:]
            k = slice(e - s, e - s + 1)
            d, _ = self.net.head_outputs(y, None if offsets is None else offsets[:, k])
        return self._correction(d, r[:, k], None if p is None else p[:, k])[0]

    def _starts(self, e: int, n: int | None) -> list[tuple[int, int]]:
        """``(start, length)`` of the windows blended at frame ``e``: the regular ones while the stream goes on;
        ``n`` (its end known): the offline method's own (:meth:`~fwstab.methods.model.Model.outputs`)."""
        T = self.T if n is None else min(self.T, n - 1)
        stride = max(1, T // 2)
        if n is None:
            top = e // stride * stride
            return [(s, T) for s in (top - stride, top) if s >= 0]
        starts = list(range(0, n - T, stride))
        if starts[-1] != n - 1 - T:
            starts.append(n - 1 - T)
        return [(s, T) for s in starts if s <= e < s + T]

    def _delta_at(self, e: int, n: int | None) -> np.ndarray:
        acc, wsum = np.zeros(4), 0.0
        starts = self._starts(e, n)
        rows = None
        if n is None and self._steps is not None:
            with torch.no_grad():
                rows = self._steps.rows([s for s, _ in starts], e)
                at = self._steps.at(e, rows)
        for s, T in starts:
            w = float(window_weights(T)[e - s])
            if n is not None:
                d = self._window(s, s + T - 1)[e - s]
            else:
                d = at[s] if rows is not None else self._window_at(s, e)
            acc += w * d
            wsum += w
        d = acc / wsum
        return d / np.linalg.norm(d)

    def _last_delta(self, n: int) -> np.ndarray:
        """The last frame (no outgoing flow): :meth:`~fwstab.methods.model.Model._last_correction`."""
        q = lambda i: self._q[i - self._base]  # noqa: E731
        v_prev = qmul(q(n - 2), self._delta[n - 2])
        if self.net.prior == "none":
            v_last = v_prev
        else:
            p = self._priors(n - 2, n)[0]
            v_last = qmul(p[1], qmul(qconj(p[0]), v_prev))
        d = qmul(qconj(q(n - 1)), v_last)
        return d if d[0] >= 0 else -d

    def _emit(self, e: int, delta: np.ndarray) -> np.ndarray:
        self._delta[e] = delta
        self._delta.pop(e - 2, None)
        q, rows = self._q[e - self._base], self._rows[e - self._base]
        v = qmul(q, delta)
        self.counts.frames += 1
        if self.budget is not None:
            share = self.budget.share(q, v, rows)
            if self.clamp:
                self.counts.pulled += share < 1.0
                self.counts.outside += share <= 0.0
                v = _toward(q, v, share)
            else:
                self.counts.outside += share < 1.0
        self._emitted = e + 1
        self._trim()
        return self._signs(v[None])[0]

    def _trim(self) -> None:
        """Forget the frames no window of a frame still to come reads (the offline method's last window, known
        at the end, starts at most ``T + 1`` frames before the end)."""
        keep = self._emitted - self.T - self.T // 2 - 2
        if keep - self._base < 64:
            return
        k = keep - self._base
        for xs in (self._t, self._q, self._rows, self._fv, self._fi, *self._final):
            del xs[:k]
        self._base = keep
        for s in [s for s in self._lstm if s < keep]:
            del self._lstm[s]
        if self._steps is not None:
            self._steps.drop(k, keep)

    # ------------------------------------------------------------------------------------------ the path
    def push(self, t: float, q: np.ndarray, q_rows: np.ndarray) -> list[np.ndarray]:
        t = float(t)
        if self._t and not t > self._t[-1]:
            raise ValueError("frame times must be strictly increasing")
        job = self._encode_start(t)
        q = np.asarray(q, dtype=np.float64)
        self._t.append(t)
        self._q.append(q)
        self._rows.append(np.asarray(q_rows, dtype=np.float64))
        self._n += 1
        self._peeked = None
        for fin, vals in zip(self._final, push_many(self._streams, np.array([t]), q[None]), strict=True):
            fin.extend(vals)
        e = self._n - 1 - self.lookahead
        if e >= 0 and self._steps is not None:  # what needs no newer step, while the worker encodes it
            with torch.no_grad():
                self._steps.rows([s for s, _ in self._starts(e, None)], e, ready=self._base + len(self._fv) - 1)
        self._encode_end(job)
        return [self._emit(e, self._delta_at(e, None))] if e >= 0 else []

    def finish(self) -> list[np.ndarray]:
        n = self._n
        self._peeked = None
        for s, fin in zip(self._streams, self._final, strict=True):
            fin.extend(s.finish())
        out = []
        for e in range(self._emitted, n):
            if n < 3:  # no network output (the offline method refuses such a clip): the real camera
                delta = _ID.copy()
            elif e == n - 1:
                delta = self._last_delta(n)
            else:
                delta = self._delta_at(e, n)
            out.append(self._emit(e, delta))
        if isinstance(self._pool, ThreadPoolExecutor):
            self._pool.shutdown(wait=False)
            self._pool = None
        return out


def model_path(method: Any, camera: CameraModel, readout: float, budget: CropBudget | None, opts: Any) -> LivePath:
    """The live path of a ``method=model`` (:class:`~fwstab.methods.model.Model`) with the live options
    (``model_lookahead``; ``path=adaptive``: kept inside the crop, ``crop=keeper`` by a
    :class:`~fwstab.live.crop.CropKeeper`, ``crop=clamp`` by the per-frame pull toward the real camera). The
    network runs on the CPU on one thread (the loop's decoder, warp and encoder use the others)."""
    if str(getattr(method, "device", "cpu")) != "cpu":
        raise InputError(None, f"live method=model runs on the CPU (method.device=cpu), not {method.device}")
    torch.set_num_threads(1)
    adaptive = getattr(opts, "path", "adaptive") == "adaptive"
    kept = adaptive and budget is not None and getattr(opts, "crop", "keeper") == "keeper"
    path = ModelPath(
        method.net,
        method.cfg,
        camera,
        readout,
        getattr(opts, "model_lookahead", None),
        None if kept else budget,
        clamp=adaptive,
        residual=float(getattr(method, "residual", 1.0)),
        where=method.checkpoint,
    )
    return KeptPath(path, CropKeeper.of(opts, budget, path.lookahead)) if kept else path

"""The live network's head inputs kept per window (:class:`StepWindows`, used by
:meth:`fwstab.live.model.ModelPath._window_at`): each frame computes only the rows it has not computed yet.

A window ``s`` blended at frame ``e`` reads its head inputs at the steps ``s .. e + A``. Per step they are the
fusion's output (causal: it reads the window's encoder features up to that step only, all final once
encoded, so a row once computed is final) and the path features (``log r``, the prior's and the bank's
offsets, relative to the window's first real camera: final once the prior there is, ``P`` frames later). So
per window the rows of the steps whose prior is final are kept; each frame adds the fusion row of the newest
step and recomputes the path features of the few steps whose prior is still provisional (the steps of all
windows in one batch). A :class:`~fwstab.models.fusion.CrossAttentionFusion` row comes from each step's query,
key and value projections (computed once per step, :meth:`FusionRows.step`); any other causal fusion is run over
the window's steps up to the row. The LSTM head is stepped from the state after the window's last final step
(:meth:`StepWindows.at`). The rows equal :meth:`~fwstab.models.network.StabNet.head_inputs` over the window to
float rounding (tested).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from fwstab.geometry.quaternion import quat_conj, quat_mul
from fwstab.models.fusion import CrossAttentionFusion
from fwstab.models.heads import causal_smooth


class FusionRows:
    """The fusion's rows of a window, step by step (module docstring). Per step (aligned with the path's steps
    from its ``_base``): the six projections of the two attention branches, in one growing buffer."""

    def __init__(self, fusion: Any) -> None:
        self.fusion = fusion
        self.attn = isinstance(fusion, CrossAttentionFusion) and fusion.v_from_i.lookahead == 0
        self._buf: torch.Tensor | None = None
        self._n = 0

    def step(self, f_v: torch.Tensor, f_i: torch.Tensor) -> None:
        """A new step's encoder features ``(dim,)`` each (no grad)."""
        if not self.attn:
            return
        a, b = self.fusion.v_from_i, self.fusion.i_from_v
        p = torch.stack([a.q(f_v), a.k(f_i), a.v(f_i), b.q(f_i), b.k(f_v), b.v(f_v)])
        if self._buf is None or self._n == len(self._buf):
            grown = p.new_empty(max(128, 2 * self._n), *p.shape)
            if self._buf is not None:
                grown[: self._n] = self._buf[: self._n]
            self._buf = grown
        self._buf[self._n] = p
        self._n += 1

    def drop(self, k: int) -> None:
        """Forget the first ``k`` steps (the path's trim)."""
        if self._buf is not None and k > 0:
            self._buf[: self._n - k] = self._buf[k : self._n].clone()
            self._n -= k

    def rows(self, f_v: list[torch.Tensor], f_i: list[torch.Tensor], i0: int, t0: int, t1: int) -> torch.Tensor:
        """``(t1 - t0 + 1, out_dim)``: the rows of steps ``t0 .. t1`` of the window whose first step is ``i0``
        (indices into the path's step lists)."""
        if not self.attn:
            fv, fi = torch.stack(f_v[i0 : t1 + 1])[None], torch.stack(f_i[i0 : t1 + 1])[None]
            return self.fusion(fv, fi)[0, t0 - i0 :]
        fu, P = self.fusion, self._buf[i0 : t1 + 1]
        j = torch.arange(i0, t1 + 1)
        mask = j[None, :] > torch.arange(t0, t1 + 1)[:, None]  # a row reads the steps up to its own

        def branch(att: Any, qi: int, query: torch.Tensor) -> torch.Tensor:
            logits = (P[t0 - i0 :, qi] @ P[:, qi + 1].T * att.scale).masked_fill(mask, float("-inf"))
            return query + torch.softmax(logits, dim=-1) @ P[:, qi + 2]

        a = fu.down_v(branch(fu.v_from_i, 0, torch.stack(f_v[t0 : t1 + 1])))
        b = fu.down_i(branch(fu.i_from_v, 3, torch.stack(f_i[t0 : t1 + 1])))
        return torch.cat([a, b], dim=-1)


class _Window:
    """One window's kept state: its first real camera's inverse (float64), its fusion rows, the head-input rows
    of its steps whose prior is final (each ``(x, offsets, r, p)``), the stepped LSTM's state and last outputs."""

    __slots__ = ("done", "final", "fused", "hc", "inv", "outs", "s")

    def __init__(self, s: int, q_s: np.ndarray) -> None:
        self.s = s
        self.inv = quat_conj(torch.as_tensor(q_s, dtype=torch.float64))
        self.fused: list[torch.Tensor] = []
        self.final: list[tuple[torch.Tensor, ...]] = []
        self.done, self.hc, self.outs = s - 1, None, []


class StepWindows:
    """The windows of a :class:`~fwstab.live.model.ModelPath` with their kept rows (module docstring)."""

    def __init__(self, path: Any) -> None:
        self.p = path
        net = path.net
        self.net, self.head = net, net.head
        self.fusion = FusionRows(net.fusion)
        self.Lh = int(net.head.lookahead)
        out = net.head.out  # a past-only output smoothing (or none) reads a shorter sequence as its start replicated
        self.causal_out = out.smooth is causal_smooth or not out.smooth_sigma > 0
        self._win: dict[int, _Window] = {}
        self._frame, self._pr = -1, {}  # this frame's path rows per (window, step)

    def step(self, f_v: torch.Tensor, f_i: torch.Tensor) -> None:
        self.fusion.step(f_v, f_i)

    def drop(self, k: int, keep: int) -> None:
        """The path forgot its first ``k`` steps; windows starting before frame ``keep`` go."""
        self.fusion.drop(k)
        for s in [s for s in self._win if s < keep]:
            del self._win[s]

    def _path_rows(self, items: list[tuple[_Window, int]]) -> list[tuple[torch.Tensor, ...]]:
        """Per ``(window, step)``: the path features row, bank offsets, ``r`` and ``p`` (float32; the priors
        final or provisional as :meth:`~fwstab.live.model.ModelPath._priors` gives them), all in one batch."""
        p, net, base = self.p, self.net, self.p._base
        ts = [t for _, t in items]
        q_abs = torch.as_tensor(np.stack([p._q[t - base] for t in ts]))
        inv = torch.stack([w.inv for w, _ in items])
        r = quat_mul(inv, q_abs).float()
        pr = bank = offsets = None
        if p._streams:
            rel = quat_mul(inv[:, None], torch.as_tensor(p._prior_rows(ts))).float()
            pr = rel[:, 0] if net.prior != "none" else None
            bank = rel[:, 1:] if net.bank else None
        if net.bank:
            offsets = net.bank_offsets(pr[None], bank[None])[0]
        feats = net.path_features(
            r[None], pr if pr is None else pr[None], offsets if offsets is None else offsets[None]
        )
        feats = feats[0]
        return [
            (feats[i], None if offsets is None else offsets[i], r[i], None if pr is None else pr[i])
            for i in range(len(items))
        ]

    def _x(self, fused: torch.Tensor, feats: torch.Tensor) -> torch.Tensor:
        """A head-input row as :meth:`~fwstab.models.network.StabNet.head_inputs` concatenates it."""
        net = self.net
        parts = [fused]
        if net.real_path:
            parts.append(feats.to(fused.dtype))
        if net.repaired_input:
            parts.append(fused.new_zeros(2))
        if net.vision_input:
            parts.append(fused.new_zeros(4))
        return torch.cat(parts) if len(parts) > 1 else fused

    def rows(
        self, starts: list[int], e: int, ready: int | None = None
    ) -> dict[int, list[tuple[torch.Tensor, ...]]] | None:
        """Per window ``s`` of ``starts``: its rows ``(x, offsets, r, p)`` at its steps ``s .. min(e + A, s + T -
        1)`` (the kept final ones and the provisional ones of this frame). ``ready``: only the steps up to
        ``ready`` are encoded yet: the work that needs no later step is done (the path features of every step,
        the final rows up to ``ready``, the LSTM's final steps: :meth:`advance`) and None returned."""
        p = self.p
        base, T, fin = p._base, p.T, p._n - 1 - p.P
        if self._frame != p._n:
            self._frame, self._pr = p._n, {}
        for s in [s for s in self._win if s < starts[0]]:  # no frame still to come reads it
            del self._win[s]
        todo: list[tuple[_Window, int]] = []
        lasts = {}
        for s in starts:
            w = self._win.get(s)
            if w is None:
                w = self._win[s] = _Window(s, p._q[s - base])
            last = lasts[s] = min(e + p.A, s + T - 1)
            top = last if ready is None else min(last, ready)
            if s + len(w.fused) <= top:
                t0 = s + len(w.fused)
                w.fused += list(self.fusion.rows(p._fv, p._fi, s - base, t0 - base, top - base).unbind(0))
            todo += [(w, t) for t in range(s + len(w.final), last + 1) if (s, t) not in self._pr]
        if todo:
            self._pr.update(zip(((w.s, t) for w, t in todo), self._path_rows(todo), strict=True))
        out = {}
        for s in starts:
            w, last = self._win[s], lasts[s]
            prov = []
            for t in range(s + len(w.final), min(last, s + len(w.fused) - 1) + 1):
                if t > fin and ready is not None:
                    break
                f, off, r, pr = self._pr[(s, t)]
                row = (self._x(w.fused[t - s], f), off, r, pr)
                if t <= fin:
                    w.final.append(row)
                else:
                    prov.append(row)
            out[s] = w.final[: last + 1 - s] + prov
        if ready is not None:
            self.advance(starts, e)
            return None
        return out

    def advance(self, starts: list[int], e: int) -> None:
        """The LSTM of each window stepped over its steps up to the last one whose stacked inputs are all final
        (and kept), where its final rows reach that far; the windows in one batch where their step counts
        agree."""
        p, head = self.p, self.head
        T, keep, fin = p.T, p._smooth_steps, p._n - 1 - p.P
        adv = []
        for s in starts:
            w = self._win[s]
            upto = e if s + T - 1 <= fin else min(e, fin - self.Lh)
            if upto <= w.done or s + len(w.final) - 1 < min(upto + self.Lh, s + T - 1):
                continue
            X = torch.stack([x for x, *_ in w.final[w.done + 1 - s :]])[None]
            S = head.stacked(X) if self.Lh else X
            adv.append((s, S[:, : upto - w.done], w.hc, upto))
        for (s, _, _, upto), (o, hc) in zip(adv, self._lstm([(x, h) for _, x, h, _ in adv]), strict=True):
            w = self._win[s]
            w.outs, w.done, w.hc = (w.outs + list(o.unbind(1)))[-keep:], upto, hc

    def at(self, e: int, rows: dict[int, list[tuple[torch.Tensor, ...]]]) -> dict[int, np.ndarray]:
        """Each window's correction at step ``e`` from its ``rows`` (:meth:`rows`), as
        :meth:`~fwstab.live.model.ModelPath._window_at` computes it: the LSTM stepped from its state after the
        last step whose stacked inputs are all final (kept, :meth:`advance`), the steps since run from it, the
        output smoothing over the last steps' outputs; the windows in one batch where their step counts
        agree."""
        p, head = self.p, self.head
        keep = p._smooth_steps
        self.advance(list(rows), e)
        prov = []
        for s, r in rows.items():
            w = self._win[s]
            if e > w.done:
                X = torch.stack([x for x, *_ in r[w.done + 1 - s :]])[None]
                S = head.stacked(X) if self.Lh else X
                prov.append((s, S[:, : e - w.done], w.hc))
        seqs = {s: self._win[s].outs for s in rows}
        for (s, _, _), (o, _) in zip(prov, self._lstm([(x, h) for _, x, h in prov]), strict=True):
            seqs[s] = seqs[s] + list(o.unbind(1))
        out: dict[int, np.ndarray] = {}
        groups: dict[int, list[int]] = {}
        for s, seq in seqs.items():
            if self.causal_out and len(seq) < keep:  # the smoothing's replicated start, made explicit
                seqs[s] = [seq[0]] * (keep - len(seq)) + seq
            groups.setdefault(len(seqs[s][-keep:]), []).append(s)
        for ss in groups.values():
            y = head.out(torch.stack([torch.cat(seqs[s][-keep:]) for s in ss]))[:, -1:]
            at = [rows[s][e - s] for s in ss]
            off = None if at[0][1] is None else torch.stack([a[1] for a in at])[:, None]
            d, _ = self.net.head_outputs(y, off)
            r = torch.stack([a[2] for a in at])[None]
            pr = None if at[0][3] is None else torch.stack([a[3] for a in at])[None]
            for s, c in zip(ss, p._correction(d.transpose(0, 1), r, pr), strict=True):
                out[s] = c
        return out

    def _lstm(self, items: list[tuple[torch.Tensor, Any]]) -> list[tuple[torch.Tensor, Any]]:
        """The LSTM over each ``(x (1, k, D), state or None)``, those of the same ``k`` in one batch."""
        res: list[Any] = [None] * len(items)
        groups: dict[int, list[int]] = {}
        for i, (x, _) in enumerate(items):
            groups.setdefault(x.shape[1], []).append(i)
        lstm = self.head.lstm
        for idx in groups.values():
            if len(idx) == 1:
                x, hc = items[idx[0]]
                res[idx[0]] = lstm(x, hc)
                continue
            zero = x.new_zeros(lstm.num_layers, 1, lstm.hidden_size)
            hs = [items[i][1] or (zero, zero) for i in idx]
            h0 = (torch.cat([h for h, _ in hs], dim=1), torch.cat([c for _, c in hs], dim=1))
            o, (h, c) = lstm(torch.cat([items[i][0] for i in idx]), h0)
            for j, i in enumerate(idx):
                res[i] = (o[j : j + 1], (h[:, j : j + 1], c[:, j : j + 1]))
        return res

"""A crop-budgeted virtual camera path (Grundmann, Kwatra, Essa 2011, "Auto-directed video stabilization with robust L1
optimal camera paths", on rotations instead of 2D motions): the path that minimises a weighted sum of the virtual
camera's angular velocity, acceleration and jerk **subject to** a caller-supplied set of inequality constraints per
frame (for ``method=optimal``: every border point of the output frame at the zoom budget maps inside the source, see
:mod:`fwstab.methods.optimal`).

Conventions (as :mod:`fwstab.smoothing.base`): ``q_real (N, 4)`` the real camera at the frames' mid-row times,
camera-to-world ``(w, x, y, z)``; the result ``q_virtual (N, 4)`` is in the same world frame. Frames are assumed
evenly spaced: the costs are per-frame differences (rad / frame, rad / frame², rad / frame³), so the weights are
dimensionless and do not depend on the frame rate's unit.

**Parametrisation.** About a reference path ``p_i`` (first the real path, then each solution in turn) the virtual
camera is ``v_i = p_i ⊗ exp(x_i)`` with a small body-frame rotation vector ``x_i`` (rad). With ``r_i = log(p_i^-1 ⊗
p_{i+1})`` and ``R_i = R(exp(r_i))``, the virtual camera's per-frame rotation is, to first order in ``x``, ``ω_i =
log(v_i^-1 ⊗ v_{i+1}) ≈ r_i + J_r^-1(r_i) (x_{i+1} - R_i^T x_i)`` (``J_r`` the right Jacobian of SO(3); exact to
first order in ``x`` for any ``r_i``); acceleration ``ω_{i+1} - ω_i``, jerk the next difference: all linear in
``x``. An optional ``follow`` term ``|log(f_i^-1 ⊗ v_i)|²`` pulls the path to a target ``f`` (the real path, or a
smoothed one: ``method=optimal`` uses Gyroflow's default path, so the budget-bound path stays on the intended motion
where a wide lens leaves room to drift), and ``follow_axes`` adds per-axis weights to it (the horizon lock: a levelled
target for the roll axis), linearised as ``log(f_i^-1 ⊗ p_i) + x_i``.

**Constraints** come from ``constraints(a, b, q) -> (c0, J)``: for frames ``[a, b)`` of the clip at the orientations
``q (b - a, 4)``, values ``c0 (n, M)`` that must stay ``>= 0`` and their Jacobians ``J (n, M, 3)`` with respect to
``x`` in ``q ⊗ exp(x)`` (any unit; rad-like: pixels over the focal length). The linearised ``c0 + J x >= -s`` holds
with one slack ``s >= 0`` per row, penalised linearly (an exact penalty: the slack stays 0 wherever the budget can
hold the frame; where it cannot, the path goes as far inside as the smoothness allows, i.e. it follows the real
camera closer, and the frame is reported). Rows that cannot become active within the step's trust region are
dropped.

**Solve.** ``norm="l2"``: a sparse QP; ``"l1"`` (Grundmann's): an LP with one bound variable per residual component;
both by Clarabel (an interior-point solver). Each window is re-linearised ``iterations`` times, the reference moving
to the last solution (the slack penalty is ``slack_weight`` times the largest cost weight, so it stays exact
whatever the weights; trust region ``trust_first`` rad per component on the first step from the real path, ``trust``
after). A tiny proximal term ``proximal |x|²`` keeps the QP strictly convex.

**Windows** (memory flat, long clips stream): windows of ``window`` frames; each keeps its first ``window -
overlap`` frames (the last window all of its own), and the next window starts ``fixed`` frames before the first
frame it has to decide, with those frames held at the kept solution (equality rows), so velocity, acceleration and
jerk continue across the seam.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from fwstab.geometry.rotations import qconj, qexp, qlog, qmatrix, qmul, right_jacobian_inv, sign_continuous

#: internal unit of the rotation vectors and constraint values: mrad (keeps the solver's numbers O(1))
_SCALE = 1000.0

ConstraintFn = Callable[[int, int, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class OptimalPathOptions:
    """Weights of the per-frame velocity / acceleration / jerk terms, the norm (``l2`` | ``l1``), windows
    (frames), re-linearisations, trust regions (rad), the slack penalty (per rad of violation) and the
    proximal weight; see the module docstring."""

    velocity: float = 1.0
    acceleration: float = 10.0
    jerk: float = 100.0
    follow: float = 0.0
    follow_axes: tuple[float, float, float] = (0.0, 0.0, 0.0)
    relative: bool = False
    norm: str = "l2"
    window: int = 240
    overlap: int = 60
    fixed: int = 3
    iterations: int = 3
    trust_first: float = 0.15
    trust: float = 0.03
    slack_weight: float = 1.0e8
    proximal: float = 1.0e-4

    def __post_init__(self) -> None:
        if self.norm not in ("l1", "l2"):
            raise ValueError(f"norm must be l1 or l2, got {self.norm!r}")
        if min(self.velocity, self.acceleration, self.jerk, self.follow, *self.follow_axes) < 0:
            raise ValueError("the weights must be >= 0")
        if self.window < self.overlap + self.fixed + 2 or self.overlap < 0 or self.fixed < 0:
            raise ValueError(f"need window >= overlap + fixed + 2, got {self.window}, {self.overlap}, {self.fixed}")
        if self.iterations < 1 or not (self.trust > 0 and self.trust_first > 0):
            raise ValueError("iterations must be >= 1 and the trust regions > 0")


@dataclass(frozen=True)
class OptimalPathResult:
    """``q_virtual (N, 4)``; ``violation (N,)``: per frame how far (in the constraints' unit) the worst
    constraint is still violated at the solution (0 = inside); solver wall time (s) and window count."""

    q_virtual: np.ndarray
    violation: np.ndarray
    seconds: float
    windows: int


def velocity_operator(ref: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """``(A, r)`` with ``ω ≈ r + A x`` (module docstring): ``A`` is ``3(n-1) x 3n`` sparse, ``r`` the
    reference's per-frame rotation vectors flattened (rad / frame)."""
    n = len(ref)
    r = qlog(qmul(qconj(ref[:-1]), ref[1:]))  # (n-1, 3)
    Jinv = right_jacobian_inv(r)
    prev = -Jinv @ np.swapaxes(qmatrix(qexp(r)), -1, -2)  # (n-1, 3, 3)
    k = np.arange(n - 1)
    rows = (3 * k[:, None, None] + np.arange(3)[None, :, None]).repeat(3, 2)
    cols = (3 * k[:, None, None] + np.arange(3)[None, None, :]).repeat(3, 1)
    data = np.concatenate([prev.reshape(-1), Jinv.reshape(-1)])
    ri = np.concatenate([rows.reshape(-1), rows.reshape(-1)])
    ci = np.concatenate([cols.reshape(-1), (cols + 3).reshape(-1)])
    A = sp.csr_matrix((data, (ri, ci)), shape=(3 * (n - 1), 3 * n))
    return A, r.reshape(-1)


def _diff(m: int) -> sp.csr_matrix:
    """Block first difference on ``m`` stacked 3-vectors: ``3(m-1) x 3m``."""
    d = sp.diags([-np.ones(m - 1), np.ones(m - 1)], [0, 1], shape=(m - 1, m))
    return sp.kron(d, sp.identity(3), format="csr")


def _terms(ref: np.ndarray, real: np.ndarray, o: OptimalPathOptions) -> list[tuple[float, sp.csr_matrix, np.ndarray]]:
    """``(weight, M, b)`` per cost term, residual ``b + M x`` (mrad units). ``real`` is the follow target."""
    n = len(ref)
    d0 = qlog(qmul(qconj(real), ref))  # follow: log(target^-1 ref exp(x)) ~ d0 + J_r^-1(d0) x
    if o.relative:
        blocks = right_jacobian_inv(d0)
        F = sp.block_diag(list(blocks), format="csr")
    else:
        F = sp.identity(3 * n, format="csr")
    d0 = d0.reshape(-1) * _SCALE
    if o.relative:  # the derivatives of the deviation from the target
        A, r = F, d0
        A, r = _diff(n) @ A, _diff(n) @ r
    else:  # the derivatives of the virtual camera itself
        A, r = velocity_operator(ref)
        A, r = A.tocsr(), r * _SCALE
    out = [(o.follow, F, d0), (o.velocity, A, r)]
    if any(w > 0 for w in o.follow_axes):  # per camera axis (x pitch, y yaw, z roll), on top of `follow`
        S = sp.diags(np.tile(np.sqrt(np.asarray(o.follow_axes, dtype=np.float64)), n))
        out.append((1.0, S @ F, S @ d0))
    m = A.shape[0] // 3
    if m >= 2:
        D1 = _diff(m)
        out.append((o.acceleration, D1 @ A, D1 @ r))
        if m >= 3:
            D2 = _diff(m - 1) @ D1
            out.append((o.jerk, D2 @ A, D2 @ r))
    return [(w, M.tocsr(), b) for w, M, b in out if w > 0]


def _solve(
    ref: np.ndarray, real: np.ndarray, n_fixed: int, c0: np.ndarray, J: np.ndarray, trust: float, o: OptimalPathOptions
) -> tuple[np.ndarray, np.ndarray]:
    """One linearised window problem: ``x (n, 3)`` rad and each frame's largest slack ``(n,)`` (constraint
    units)."""
    n = len(ref)
    nx = 3 * n
    terms = _terms(ref, real, o)
    c0s, Js = c0 * _SCALE, J  # J: constraint units per rad = mrad per mrad after scaling both
    tr = trust * _SCALE
    # constraint rows that can become active within the trust region (free frames only)
    reach = np.abs(Js).sum(-1) * tr
    keep = c0s <= reach + 1e-9
    keep[:n_fixed] = False
    fi, mi = np.nonzero(keep)
    ncon = len(fi)
    nt = sum(M.shape[0] for _, M, _ in terms) if o.norm == "l1" else 0
    ns = ncon  # one slack per constraint row
    nz = nx + ns + nt
    # objective
    Pd = sp.csr_matrix((nz, nz))
    q = np.zeros(nz)
    q[nx : nx + ns] = o.slack_weight * max(1.0, o.velocity, o.acceleration, o.jerk, o.follow, *o.follow_axes) / _SCALE
    blocks_A, blocks_b, cones = [], [], []
    if o.norm == "l2":
        Px = o.proximal * sp.identity(nx, format="csr")
        for w, M, b in terms:
            Px = Px + w * (M.T @ M)
            q[:nx] += w * (M.T @ b)
        Pd = sp.block_diag([2.0 * Px, sp.csr_matrix((ns + nt, ns + nt))], format="csc")
        q[:nx] *= 2.0
    else:
        Pd = sp.block_diag([2.0 * o.proximal * sp.identity(nx), sp.csr_matrix((ns + nt, ns + nt))], format="csc")
        off = nx + ns
        for w, M, b in terms:
            m = M.shape[0]
            q[off : off + m] = w
            T = sp.csr_matrix((np.ones(m), (np.arange(m), off + np.arange(m))), shape=(m, nz))
            Mz = sp.hstack([M, sp.csr_matrix((m, nz - nx))], format="csr")
            blocks_A += [Mz - T, -Mz - T]  # |b + M x| <= t
            blocks_b += [-b, b]
            cones.append(2 * m)
            off += m
    # fixed frames: x = 0 (equality rows first: Clarabel takes cones in order)
    eq_rows = []
    if n_fixed > 0:
        k = 3 * n_fixed
        eq_rows = [sp.csr_matrix((np.ones(k), (np.arange(k), np.arange(k))), shape=(k, nz))]
    # -(c0 + J x) - s <= 0
    if ncon:
        cols = 3 * fi[:, None] + np.arange(3)[None, :]
        G = sp.csr_matrix((-Js[fi, mi].reshape(-1), (np.arange(ncon).repeat(3), cols.reshape(-1))), shape=(ncon, nz))
        G = G - sp.csr_matrix((np.ones(ncon), (np.arange(ncon), nx + np.arange(ncon))), shape=(ncon, nz))
        blocks_A.append(G)
        blocks_b.append(c0s[fi, mi])
        cones.append(ncon)
    # s >= 0, trust region |x| <= tr
    if ns:
        blocks_A.append(-sp.eye(ns, nz, k=nx, format="csr"))
        blocks_b.append(np.zeros(ns))
        cones.append(ns)
    Ix = sp.eye(nx, nz, format="csr")
    blocks_A += [Ix, -Ix]
    blocks_b += [np.full(nx, tr), np.full(nx, tr)]
    cones.append(2 * nx)
    A = sp.vstack(eq_rows + blocks_A, format="csc")
    bvec = np.concatenate([np.zeros(3 * n_fixed), *blocks_b])
    cone_list = ([clarabel.ZeroConeT(3 * n_fixed)] if n_fixed else []) + [clarabel.NonnegativeConeT(sum(cones))]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    sol = clarabel.DefaultSolver(Pd, q, A, bvec, cone_list, settings).solve()
    z = np.asarray(sol.x, dtype=np.float64)
    if z.size != nz or not np.all(np.isfinite(z)):
        return np.zeros((n, 3)), np.zeros(n)
    slack = np.zeros(n)
    np.maximum.at(slack, fi, np.maximum(z[nx : nx + ns], 0.0) / _SCALE)
    return z[:nx].reshape(n, 3) / _SCALE, slack


def _window(
    ref: np.ndarray,
    n_fixed: int,
    a: int,
    constraints: ConstraintFn,
    o: OptimalPathOptions,
    target: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Re-linearised solves of one window starting at clip frame ``a``; the path and its violation."""
    ref = sign_continuous(ref)
    real = sign_continuous(target) if target is not None else ref.copy()
    for it in range(o.iterations):
        c0, J = constraints(a, a + len(ref), ref)
        trust = o.trust_first if it == 0 else o.trust
        x, _ = _solve(ref, real, n_fixed, np.asarray(c0, float), np.asarray(J, float), trust, o)
        x[:n_fixed] = 0.0
        ref = sign_continuous(qmul(ref, qexp(x)))
    c0, _ = constraints(a, a + len(ref), ref)
    return ref, np.maximum(0.0, -np.asarray(c0, float).min(axis=1))


def optimal_path(
    q_real: np.ndarray,
    constraints: ConstraintFn,
    options: OptimalPathOptions | None = None,
    q_follow: np.ndarray | None = None,
) -> OptimalPathResult:
    """The crop-budgeted smooth path for ``q_real (N, 4)`` over overlapping windows (module docstring);
    ``q_follow (N, 4)``: the path the ``follow`` term pulls to (default the real path)."""
    o = OptimalPathOptions() if options is None else options
    q_real = sign_continuous(np.asarray(q_real, dtype=np.float64))
    q_real = q_real / np.linalg.norm(q_real, axis=1, keepdims=True)
    N = len(q_real)
    t0 = time.perf_counter()
    out = q_real.copy()
    viol = np.zeros(N)
    if N < 2:
        return OptimalPathResult(out, viol, 0.0, 0)
    start = committed = windows = 0
    while committed < N:
        end = min(N, start + o.window)
        ref = q_real[start:end].copy()
        n_fixed = committed - start
        ref[:n_fixed] = out[start:committed]
        if n_fixed:  # the real path continues on the kept solution's hemisphere
            ref = sign_continuous(ref)
        tgt = None if q_follow is None else q_follow[start:end]
        q, v = _window(ref, n_fixed, start, constraints, o, tgt)
        keep_to = end if end == N else max(end - o.overlap, committed + 1)
        out[committed:keep_to] = q[committed - start : keep_to - start]
        viol[committed:keep_to] = v[committed - start : keep_to - start]
        committed = keep_to
        start = max(0, committed - o.fixed)
        windows += 1
    return OptimalPathResult(sign_continuous(out), viol, time.perf_counter() - t0, windows)

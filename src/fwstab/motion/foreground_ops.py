"""Building blocks of foreground-motion removal (:mod:`fwstab.motion.foreground`): the hole fill, the robust
polynomial model of a flow field, the 2-means, mask cleanup, the texture measure and the two geometric tests
(pixels carried out of the next frame, the occluded-background band).

Conventions as :mod:`fwstab.motion.foreground`: flow float32 ``(2, H, W)`` ``(u, v)`` from frame i to i+1,
masks bool ``(H, W)``.
"""

from __future__ import annotations

import cv2
import numpy as np


def fill_masked(flow: np.ndarray, mask: np.ndarray, max_iterations: int | None = None) -> np.ndarray:
    """Fill the vectors of ``flow`` (2, H, W) under ``mask`` (H, W, True = to fill) by the mean of their valid
    8-neighbours (the 3x3 window), ring by ring: each pass fills every masked pixel that has at least one
    valid neighbour, and those become valid for the next pass, until nothing is left (or ``max_iterations``
    passes: what was not reached keeps its value). Valid pixels are never changed. With no valid pixel at
    all the flow is returned unchanged (a copy).

    Vectorised: per pass ``boxFilter(flow * valid) / boxFilter(valid)`` (unnormalised 3x3 sums, zero outside
    the image; both flow components in one 2-channel filter) on the hole's bounding box only."""
    f = np.array(flow, dtype=np.float32, copy=True)
    m = np.asarray(mask, dtype=bool)
    if f.ndim != 3 or f.shape[0] != 2 or m.shape != f.shape[1:]:
        raise ValueError(f"fill_masked: flow (2, H, W) and mask (H, W) expected, got {f.shape} and {m.shape}")
    if not m.any() or m.all():
        return f
    ys, xs = np.nonzero(m)
    H, W = m.shape
    # a pass only reaches one pixel further; a margin of 1 around the hole's bounding box holds all the
    # valid neighbours that can ever contribute
    y0, y1 = max(ys.min() - 1, 0), min(ys.max() + 2, H)
    x0, x1 = max(xs.min() - 1, 0), min(xs.max() + 2, W)
    hole = m[y0:y1, x0:x1]
    comps = [np.ascontiguousarray(f[c, y0:y1, x0:x1]) for c in range(2)]
    for comp in comps:
        comp[hole] = 0.0  # invalid vectors are zero, so a box sum of a component sums the valid ones only
    todo = hole.astype(np.uint8) * 255
    valid = (~hole).astype(np.float32)
    one = np.ones_like(valid)
    it = 0
    # OpenCV ops throughout (masked copies: faster than numpy boolean indexing)
    while cv2.countNonZero(todo):
        if max_iterations is not None and it >= max_iterations:
            break
        den = cv2.boxFilter(valid, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
        ring = cv2.bitwise_and(cv2.compare(den, 0.5, cv2.CMP_GT), todo)
        if not cv2.countNonZero(ring):  # cannot happen: the box always holds a valid pixel
            break
        for comp in comps:
            num = cv2.boxFilter(comp, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
            cv2.copyTo(cv2.divide(num, den), ring, comp)
        cv2.copyTo(one, ring, valid)
        todo = cv2.bitwise_and(todo, cv2.bitwise_not(ring))
        it += 1
    left = todo > 0  # max_iterations reached: what was not reached keeps its value
    for c, comp in enumerate(comps):
        if left.any():
            comp[left] = f[c, y0:y1, x0:x1][left]
        f[c, y0:y1, x0:x1] = comp
    return f


def _poly_basis(xn: np.ndarray, yn: np.ndarray, degree: int) -> np.ndarray:
    cols = [xn**i * yn**j for i in range(degree + 1) for j in range(degree + 1 - i)]
    return np.stack(cols, -1)


def robust_poly_fit(
    field: np.ndarray,
    degree: int = 3,
    max_samples: int = 4096,
    iterations: int = 8,
    min_inlier_px: float = 0.5,
    sample: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, float]:
    """A smooth model of the majority motion of ``field`` (2, H, W): per component a polynomial of total
    degree ``degree`` in normalised x, y, fitted by iteratively trimmed least squares on a regular subsample
    (each pass keeps the vectors within twice the median distance to the previous fit, at least
    ``min_inlier_px``: strict enough that a moving object does not bend a cubic towards itself).
    ``sample = (rows, cols, use)`` gives the subsample grid and which of its points to use.
    Returns ``(model (2, H, W) float32, inlier fraction of the last pass)`` (:func:`poly_fit` then
    :func:`poly_model`)."""
    _, H, W = field.shape
    if sample is None:
        step = max(1, int(np.ceil(np.sqrt(H * W / max(max_samples, 16)))))
        ys, xs = np.arange(step // 2, H, step), np.arange(step // 2, W, step)
        sample = (ys, xs, np.ones((len(ys), len(xs)), bool))
    ys, xs, _ = sample
    coef, inl = poly_fit(field[:, ys[:, None], xs[None, :]], sample, (H, W), degree, iterations, min_inlier_px)
    return poly_model(coef, degree, (H, W)), inl


def poly_fit(
    values: np.ndarray,
    sample: tuple[np.ndarray, np.ndarray, np.ndarray],
    size: tuple[int, int],
    degree: int = 3,
    iterations: int = 8,
    min_inlier_px: float = 0.5,
) -> tuple[np.ndarray, float]:
    """The fit of :func:`robust_poly_fit` from the values ``(2, len(rows), len(cols))`` of a field of ``size =
    (H, W)`` on the grid ``sample = (rows, cols, use)``: ``(coefficients (K, 2), inlier fraction)``."""
    ys, xs, use = sample
    H, W = size
    s = max(H, W) / 2.0
    gy, gx = np.meshgrid((ys - (H - 1) / 2) / s, (xs - (W - 1) / 2) / s, indexing="ij")
    A = _poly_basis(gx[use], gy[use], degree).astype(np.float64)
    b = values[:, use].T.astype(np.float64)  # (n, 2)
    keep = np.isfinite(b).all(1)
    b = np.where(np.isfinite(b), b, 0.0)
    coef = np.zeros((A.shape[1], 2))
    for _ in range(max(1, iterations)):
        if keep.sum() < A.shape[1] * 3:
            break
        coef, *_ = np.linalg.lstsq(A[keep], b[keep], rcond=None)
        r = np.linalg.norm(b - A @ coef, axis=1)
        new = np.isfinite(r) & (r <= max(2.0 * float(np.median(r[keep])), min_inlier_px))
        if np.array_equal(new, keep):
            break
        keep = new
    return coef, float(keep.mean()) if keep.size else 0.0


def poly_model(
    coef: np.ndarray, degree: int, size: tuple[int, int], rows: np.ndarray | None = None, cols: np.ndarray | None = None
) -> np.ndarray:
    """The polynomial of :func:`poly_fit` evaluated at every pixel of a field of ``size = (H, W)``, or on the
    grid ``rows x cols`` only (the same values): ``(2, h, w)`` float32."""
    H, W = size
    s = max(H, W) / 2.0
    # evaluate separably: model_c = Vy @ C @ Vx^T, Vy[:, j] = y^j, Vx[:, i] = x^i, C[j, i] = coef of x^i y^j
    xn = ((np.arange(W) if cols is None else cols) - (W - 1) / 2) / s
    yn = ((np.arange(H) if rows is None else rows) - (H - 1) / 2) / s
    Vx = np.stack([xn**i for i in range(degree + 1)], 1)
    Vy = np.stack([yn**j for j in range(degree + 1)], 1)
    model = np.empty((2, len(yn), len(xn)), np.float32)
    for c in range(2):
        C = np.zeros((degree + 1, degree + 1))
        k = 0
        for i in range(degree + 1):
            for j in range(degree + 1 - i):
                C[j, i] = coef[k, c]
                k += 1
        model[c] = Vy @ C @ Vx.T
    return model


def two_means(x: np.ndarray, iterations: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """2-means (cv2.kmeans) on ``x`` (n, 2); deterministic initial labels: the 10 % of vectors farthest from
    the median against the rest. Returns ``(centroids (2, 2), labels (n,))``."""
    x = np.ascontiguousarray(x, dtype=np.float32)
    d = np.linalg.norm(x - np.median(x, axis=0), axis=1)
    init = (d > np.quantile(d, 0.9)).astype(np.int32)
    if init.min() == init.max():  # all equal: any split
        init[: len(init) // 2] = 1
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, iterations, 1e-4)
    _, labels, centers = cv2.kmeans(x, 2, init.reshape(-1, 1).copy(), crit, 1, cv2.KMEANS_USE_INITIAL_LABELS)
    return centers.astype(np.float64), labels.ravel()


def _ellipse(k: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))


def clean_mask(mask: np.ndarray, open_size: int, close_size: int, min_area: float, grow: int = 0) -> np.ndarray:
    """Opening, small-component removal (``min_area`` as a fraction of the frame), closing, then dilation
    (``grow`` > 0) or erosion (``grow`` < 0) by ``|grow|`` pixels."""
    m = mask.astype(np.uint8)
    if open_size > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, _ellipse(open_size))
    if min_area > 0 and m.any():
        _, lab, st, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        small = st[:, cv2.CC_STAT_AREA] < min_area * m.size
        small[0] = True  # background label
        m = (~small[lab]).astype(np.uint8)
    if close_size > 1 and m.any():
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, _ellipse(close_size))
    if grow > 0 and m.any():
        m = cv2.dilate(m, _ellipse(2 * grow + 1))
    elif grow < 0 and m.any():
        m = cv2.erode(m, _ellipse(2 * -grow + 1))
    return m.astype(bool)


def texture_map(image: np.ndarray, block: int = 7) -> np.ndarray:
    """Smaller eigenvalue of the ``block`` x ``block`` structure tensor of a uint8 frame (OpenCV's
    ``cornerMinEigenVal`` scaling: ~0 on flat sky, ~1e-4..1e-3 on ground texture, more on strong texture)."""
    img = np.ascontiguousarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    return cv2.cornerMinEigenVal(img, block, 3)


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    """``mask`` with every region of ~mask that does not touch the image border added."""
    n, lab = cv2.connectedComponents((~mask).astype(np.uint8), connectivity=4)
    if n <= 1:
        return mask
    border = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    hole = np.ones(n, bool)
    hole[border] = False
    hole[0] = False  # label 0 = the mask itself
    return mask | hole[lab]


def restrict_to_texture(mask: np.ndarray, textured: np.ndarray, close_size: int) -> np.ndarray:
    """Keep the textured part of the mask and the textureless pixels it encloses: flow in textureless regions
    carries no evidence of its own (DIS spreads a neighbour's motion into flat sky), so a textureless pixel
    is foreground only inside a textured foreground outline (a uniform object interior)."""
    mt = mask & textured
    if close_size > 1 and mt.any():
        mt = cv2.morphologyEx(mt.astype(np.uint8), cv2.MORPH_CLOSE, _ellipse(close_size)).astype(bool)
    return mask & _fill_holes(mt)


def leaving_pixels(flow: np.ndarray, margin: float) -> np.ndarray:
    """Pixels that ``flow`` moves to within ``margin`` px of the border of the next frame, or beyond it."""
    _, H, W = flow.shape
    x = np.arange(W, dtype=np.float32)[None, :] + flow[0]
    y = np.arange(H, dtype=np.float32)[:, None] + flow[1]
    out = (x < margin) | (x > W - 1 - margin) | (y < margin) | (y > H - 1 - margin)
    return out | ~np.isfinite(x) | ~np.isfinite(y)


def drop_occluded(moving: np.ndarray, resid: np.ndarray) -> np.ndarray:
    """The part of ``moving`` that is the object in frame i, without the background it occludes in frame i+1.

    Flow from i to i+1 has no answer for background pixels that the object covers in frame i+1; patch-based
    flow gives them the object's motion, so the moving region is ``M = O ∪ (O + r)``, the object ``O`` and
    the band ``O + r`` it sweeps, where ``r = flow - background flow`` is the object's residual (the
    background flow estimated by the fill). For a convex object ``x ∈ O ⟺ x ∈ M and x + r(x) ∈ M``
    (an object pixel lands in the band; a band pixel lands past it). Pixels that land outside the frame are
    kept."""
    H, W = moving.shape
    mx = np.arange(W, dtype=np.float32)[None, :] + resid[0]
    my = np.arange(H, dtype=np.float32)[:, None] + resid[1]
    # nearest-pixel lookup of the moving mask at x + r(x); outside the frame counts as "lands in M" (kept)
    land = cv2.remap(moving.astype(np.uint8), mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=1)
    return moving & (land > 0)

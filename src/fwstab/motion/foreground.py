"""Foreground-motion removal (SPEC 5.4, the paper's section 3): 2-means on each flow field's vectors, keep the
background cluster, fill the removed vectors from the mean of their valid 3x3 neighbours until filled.

Conventions: flow is float32 ``(2, H, W)`` ``(u, v)`` from frame i to frame i+1 (SPEC 2). ``mask`` is bool
``(H, W)``, True = a moving object *in frame i*; ``filled`` is the set of vectors replaced in
``flow_clean`` (the mask plus the background the object occludes in frame i+1 plus a ``fill_margin``).

The paper keeps "the background cluster" without saying how it is chosen or what is clustered. Here:

1. **What is clustered.** With a predicted background flow (``predicted``: the rotational flow of the
   gyro-integrated orientations, :func:`fwstab.motion.rotational_flow.rotational_flow`) the 2-means runs on
   the *residual* ``flow - predicted``: the camera rotation cancels, the background's residual gathers near
   zero however much the flow varies across the frame (roll, the fisheye's edges), and a moving object's
   residual (its own motion minus the camera's) stands apart. A robust affine model of the residual
   (``poly_degree_predicted``) is subtracted too, absorbing small smooth errors of the prediction (sync,
   gyro bias). Without a prediction a robust cubic polynomial in x, y (``poly_degree``) is fitted to the
   flow itself (iteratively trimmed least squares on the textured pixels; the fisheye rotational flow of a
   few degrees per frame is close to a cubic) and the 2-means runs on the flow minus that model. The
   paper's literal variant (2-means on raw flow vectors, ``poly_degree: null`` without a prediction) splits
   the background itself whenever the rotation varies across the frame. The fit and the 2-means use a
   regular subsample of at most ``max_samples`` vectors; every pixel is then assigned to the nearer
   centroid.
2. **Which cluster is background.** With a prediction: the cluster whose vectors agree with it (the smaller
   median ``|flow - predicted|``), not the larger one, so an object filling most of the frame is still
   found; if that cluster holds less than ``min_background_fraction`` of the vectors the prediction is taken
   as unreliable and the larger cluster is kept. Without a prediction: the larger cluster.
3. **No moving object.** 2-means always splits the data in two. The split is taken as real only when the
   centroids are at least ``min_separation`` px apart *and* its contrast, the separation over the pooled
   spread of the two clusters along the line joining the centroids, reaches ``min_contrast`` (a unimodal
   cloud cut in two has a contrast of ~1.9, a distinct object far more); otherwise the mask is empty.
   ``max_splits > 1`` splits the kept cluster again while the split stays distinct (several independently
   moving objects); one split was best on the synthetic set.
4. **Unreliable vectors are no evidence.** With the frame (``image``), textureless pixels (structure-tensor
   minimum eigenvalue below ``min_texture``: flat sky, where DIS spreads a neighbour's motion) are left out
   of the fit and the 2-means and are foreground only inside a textured foreground outline. Pixels that the
   background motion carries out of the next frame (within ``edge_margin`` px of its border) have no match
   and are never foreground. Pass the frame: without it, flow errors in flat sky count as motion.
5. **Cleanup.** Opening (``open_size``) drops isolated outliers, connected components smaller than
   ``min_area`` (fraction of the frame) are dropped, closing (``close_size``) fills pinholes.
6. **Occlusion.** The flow from i to i+1 has no answer for the background that the object covers in frame
   i+1; patch-based flow gives it the object's motion, so the moving region is the object plus the band it
   sweeps. The band is found geometrically (:func:`~fwstab.motion.foreground_ops.drop_occluded`) and removed
   from ``mask`` (it is not the object in frame i) but its vectors are filled (they are wrong). Finally the
   mask is eroded by ``-grow`` px (default 1: DIS's 8-px patches carry the object's motion ~a pixel past its
   outline; use 0 for a sharper backend).

The fill (SPEC 5.4) replaces the ``filled`` vectors by the mean of their valid 3x3 neighbours, ring by
ring until the hole is closed (:func:`~fwstab.motion.foreground_ops.fill_masked`, vectorised with box
filters).

The building blocks (fill, robust fit, 2-means, mask cleanup, texture) are in
:mod:`fwstab.motion.foreground_ops`; this module holds the decision logic and the config targets.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from fwstab.motion.foreground_ops import (
    clean_mask,
    drop_occluded,
    fill_masked,
    leaving_pixels,
    poly_fit,
    poly_model,
    restrict_to_texture,
    robust_poly_fit,
    texture_map,
    two_means,
)

__all__ = [
    "VERSION",
    "ForegroundParams",
    "ForegroundResult",
    "KMeansForeground",
    "NoForeground",
    "clean_mask",
    "fill_masked",
    "remove_foreground",
    "robust_poly_fit",
    "texture_map",
]

VERSION = 1


@dataclass(frozen=True)
class ForegroundResult:
    """``mask`` (H, W) bool foreground of frame i; ``flow_clean`` (2, H, W) float32 with the masked vectors
    filled from their neighbours; ``background_label`` the 2-means label kept as background (-1 when no
    split was made); ``stats`` what was decided and why (centroids, separation, fractions, reason)."""

    mask: np.ndarray
    flow_clean: np.ndarray
    background_label: int
    stats: dict[str, Any] = field(default_factory=dict)
    filled: np.ndarray | None = None  # (H, W) bool: the vectors replaced in flow_clean (default: the mask)

    def __post_init__(self) -> None:
        if self.filled is None:
            object.__setattr__(self, "filled", self.mask)


# ------------------------------------------------------------------------------------------- removal
@dataclass(frozen=True)
class ForegroundParams:
    """Parameters of :func:`remove_foreground` (see the module docstring); pixel values are at the working
    resolution."""

    min_separation: float = 0.5  # px: 2-means centroids closer than this = no moving object
    min_contrast: float = 2.5  # separation / pooled spread along it below this = one cluster (no object)
    max_splits: int = 1  # 2-means rounds on the kept cluster (> 1: several independently moving objects)
    poly_degree: int | None = 3  # robust model of the flow subtracted without a prediction (None: off)
    poly_degree_predicted: int | None = 1  # robust model of flow - predicted subtracted (None: off)
    max_samples: int = 1024  # vectors used for the fit and the 2-means (a regular subsample)
    min_background_fraction: float = 0.25  # the prediction-agreeing cluster must hold at least this much
    min_texture: float = 1e-4  # structure-tensor min eigenvalue below which a pixel is textureless
    open_size: int = 3  # px, opening kernel (0/1: off)
    close_size: int = 5  # px, closing kernel (0/1: off)
    min_area: float = 0.002  # fraction of the frame: smaller connected components are dropped
    occlusion: bool = True  # drop the occluded-background band from the mask (its vectors are still filled)
    grow: int = -1  # px: dilate (> 0) or erode (< 0) the final mask
    fill_margin: int = 2  # px: the filled region is the moving region grown by this
    edge_margin: float = 1.0  # px: pixels the background flow moves this close to the border are no object
    max_fill_iterations: int | None = None  # None: fill until the hole is closed


def remove_foreground(
    flow: np.ndarray, predicted: np.ndarray | None = None, image: np.ndarray | None = None, **params: Any
) -> ForegroundResult:
    """Foreground mask and background-only flow of one flow field (see the module docstring).

    Args:
        flow: (2, H, W) flow from frame i to i+1.
        predicted: optional (2, H, W) predicted background (rotational, gyro) flow of the same pair.
        image: optional uint8 frame i (H, W) (or BGR): textureless pixels, where flow is unreliable, are left
            out of the fit and the 2-means, and mask components that are mostly textureless are dropped.
        **params: fields of :class:`ForegroundParams`.
    """
    p = ForegroundParams(**params)
    f = np.asarray(flow, dtype=np.float32)
    if f.ndim != 3 or f.shape[0] != 2:
        raise ValueError(f"remove_foreground: flow must be (2, H, W), got {f.shape}")
    _, H, W = f.shape
    pred = None
    if predicted is not None:
        pred = np.asarray(predicted, dtype=np.float32)
        if pred.shape != f.shape:
            raise ValueError(f"predicted flow {pred.shape} differs from flow {f.shape}")
    textured = None
    if image is not None:
        if np.asarray(image).shape[:2] != (H, W):
            raise ValueError(f"image {np.asarray(image).shape} does not match flow {f.shape}")
        textured = texture_map(image) >= p.min_texture
    stats: dict[str, Any] = {"predicted": pred is not None}
    empty = np.zeros((H, W), bool)

    # a regular subsample of the reliable vectors: fit, 2-means and the cluster choice run on it
    step = max(1, int(np.ceil(np.sqrt(H * W / max(p.max_samples, 16)))))
    ys = np.arange(step // 2, H, step)
    xs = np.arange(step // 2, W, step)
    # the residual (flow - predicted - model) is made at the samples first; every pixel's only once a split
    # needs it (the same values)
    r0s = f[:, ys[:, None], xs[None, :]]
    if pred is not None:
        r0s = r0s - pred[:, ys[:, None], xs[None, :]]
    sel = np.isfinite(r0s).all(0)
    if textured is not None:
        sel &= textured[ys[:, None], xs[None, :]]
        stats["textured_fraction"] = float(textured.mean())
    # pixels whose background motion takes them out of frame i+1 have no match: never foreground
    leaving = leaving_pixels(pred if pred is not None else f, p.edge_margin)
    sel &= ~leaving[ys[:, None], xs[None, :]]
    stats["leaving_fraction"] = float(leaving.mean())
    rs, coef = r0s, None
    degree = int((p.poly_degree if pred is None else p.poly_degree_predicted) or 0)
    if degree:
        coef, inl = poly_fit(r0s, (ys, xs, sel), (H, W), degree)
        rs = r0s - poly_model(coef, degree, (H, W), ys, xs)
        stats["poly_inlier_fraction"] = inl
    sample = rs[:, sel].T  # (n, 2)
    agree = np.hypot(*r0s[:, sel]) if pred is not None else None
    if len(sample) < 16:
        return ForegroundResult(empty, f.copy(), -1, {**stats, "reason": "too few reliable vectors"})

    # repeated 2-means: split off the cluster that is not background until the rest is one cluster
    n_all = len(sample)
    active = np.arange(n_all)
    splits: list[tuple[np.ndarray, np.ndarray]] = []
    levels: list[dict[str, Any]] = []
    first_bg = -1
    for _ in range(max(1, p.max_splits)):
        if len(active) < 16:
            break
        centers, lab = two_means(sample[active])
        sep = float(np.linalg.norm(centers[0] - centers[1]))
        frac = [float((lab == k).sum()) / n_all for k in (0, 1)]
        u = (centers[1] - centers[0]) / max(sep, 1e-12)
        proj = sample[active] @ u
        spread = np.sqrt(sum(float(proj[lab == k].var()) if frac[k] > 0 else 0.0 for k in (0, 1)))
        contrast = sep / max(spread, 1e-6)
        lvl: dict[str, Any] = {
            "centroids": centers.round(4).tolist(),
            "separation": sep,
            "contrast": contrast,
            "fraction": frac,
        }
        levels.append(lvl)
        if sep < p.min_separation or contrast < p.min_contrast:
            lvl["decision"] = "clusters not distinct"
            break
        larger = int(frac[1] > frac[0])
        if agree is not None:
            med = [float(np.median(agree[active][lab == k])) if frac[k] > 0 else np.inf for k in (0, 1)]
            bg = int(med[1] < med[0])
            lvl["median_disagreement"] = med
            if frac[bg] < p.min_background_fraction:
                bg = larger
                lvl["decision"] = "prediction-agreeing cluster too small: kept the larger"
            else:
                lvl["decision"] = "kept the cluster agreeing with the prediction"
        else:
            bg = larger
            lvl["decision"] = "kept the larger cluster"
        if first_bg < 0:
            first_bg = bg
        splits.append((centers[bg], centers[1 - bg]))
        active = active[lab == bg]
    stats["levels"] = levels
    stats["separation"] = levels[0]["separation"]
    if not splits:
        stats["reason"] = "clusters not distinct"
        return ForegroundResult(empty, f.copy(), -1, stats)

    resid = f if pred is None else f - pred
    if coef is not None:
        resid = resid - poly_model(coef, degree, (H, W))
    raw = np.zeros((H, W), bool)
    for cb, cf in splits:  # a pixel is foreground when any split put it on the far side
        db = (resid[0] - cb[0]) ** 2 + (resid[1] - cb[1]) ** 2
        df = (resid[0] - cf[0]) ** 2 + (resid[1] - cf[1]) ** 2
        raw |= df < db
    raw &= ~leaving
    if textured is not None:
        raw = restrict_to_texture(raw, textured, p.close_size)
    moving = clean_mask(raw, p.open_size, p.close_size, p.min_area, 0)
    stats["splits"] = len(splits)
    if not moving.any():
        stats.update(mask_fraction=0.0, reason="nothing left after cleanup")
        return ForegroundResult(moving, f.copy(), first_bg, stats, filled=moving)
    filled = clean_mask(moving, 0, 0, 0.0, p.fill_margin)
    clean = fill_masked(f, filled, p.max_fill_iterations)
    mask = moving
    if p.occlusion:
        mask = drop_occluded(moving, f - clean)
        stats["occluded_fraction"] = float((moving & ~mask).mean())
    mask = clean_mask(mask, p.open_size, 0, p.min_area, p.grow)
    stats["mask_fraction"] = float(mask.mean())
    stats["filled_fraction"] = float(filled.mean())
    stats["reason"] = levels[0]["decision"] if mask.any() else "nothing left after cleanup"
    return ForegroundResult(mask, clean, first_bg, stats, filled=filled)


# ------------------------------------------------------------------------------------------- config targets
class KMeansForeground:
    """Config target (``conf/motion/foreground/kmeans.yaml``): ``fg(flow, predicted=None, image=None)`` ->
    :class:`ForegroundResult`, with :class:`ForegroundParams` fixed at construction."""

    name = "kmeans"
    enabled = True

    def __init__(self, **params: Any) -> None:
        self.params = ForegroundParams(**params)

    def __call__(
        self, flow: np.ndarray, predicted: np.ndarray | None = None, image: np.ndarray | None = None
    ) -> ForegroundResult:
        return remove_foreground(flow, predicted, image, **asdict(self.params))

    def cache_key(self) -> dict[str, Any]:
        return {"foreground": self.name, "version": VERSION, "params": asdict(self.params)}

    def __repr__(self) -> str:
        return f"KMeansForeground({self.params})"


class NoForeground:
    """The ``fg_removal: false`` ablation (``conf/motion/foreground/none.yaml``): an empty mask and the flow
    unchanged (same call signature as :class:`KMeansForeground`)."""

    name = "none"
    enabled = False

    def __call__(
        self, flow: np.ndarray, predicted: np.ndarray | None = None, image: np.ndarray | None = None
    ) -> ForegroundResult:
        f = np.asarray(flow, dtype=np.float32)
        empty = np.zeros(f.shape[1:], bool)
        return ForegroundResult(empty, f.copy(), -1, {"reason": "foreground removal off"}, filled=empty)

    def cache_key(self) -> dict[str, Any]:
        return {"foreground": self.name, "version": VERSION, "params": {}}

    def __repr__(self) -> str:
        return "NoForeground()"

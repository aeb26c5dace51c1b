"""The warp backend interface: how a coarse grid (:mod:`fwstab.warp.grid`) becomes the pixels of a 4:2:0 frame.

A backend ``prepare``\\ s each frame's :class:`~fwstab.warp.grid.CoarseGrid` ahead of the warp (the stabilize
pipeline does it in its maps thread: dense maps for OpenCV, the chroma grid for the native kernel) and then
warps the Y, U, V planes with what ``prepare`` returned. :func:`prepare_stream` pairs each prepared frame with
its backend (:class:`PreparedWarp`), so a consumer warps without knowing which backend it has.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from fwstab.warp.grid import CoarseGrid

#: Y, U, V planes of a 4:2:0 frame: uint8 ``(H, W)``, ``(ceil(H/2), ceil(W/2))`` x 2
Planes = tuple[np.ndarray, np.ndarray, np.ndarray]
#: the value of each plane outside the source: video black, limited range
VIDEO_BLACK = (16, 128, 128)


class WarpBackend(Protocol):
    """A warp implementation (``name``: the ``warp.kernel`` value it implements)."""

    name: str

    def prepare(self, grid: CoarseGrid) -> Any:
        """What :meth:`warp_yuv420` needs for this frame (may be computed in another thread)."""
        ...

    def warp_yuv420(
        self, planes: Planes, prepared: Any, out: Planes | None = None, border: tuple[int, int, int] = VIDEO_BLACK
    ) -> Planes:
        """Warp the Y, U, V planes; ``out``: preallocated destination planes (written in place and returned,
        any row stride); ``border``: each plane's value outside the source."""
        ...


@dataclass(frozen=True)
class PreparedWarp:
    """One frame ready to warp: its backend and what the backend prepared."""

    backend: WarpBackend
    prepared: Any

    def warp_yuv420(
        self, planes: Planes, out: Planes | None = None, border: tuple[int, int, int] = VIDEO_BLACK
    ) -> Planes:
        return self.backend.warp_yuv420(planes, self.prepared, out, border)


def prepare_stream(backend: WarpBackend, grids: Iterable[CoarseGrid]) -> Iterator[PreparedWarp]:
    """Each grid prepared by ``backend``, lazily (the preparing runs in whoever iterates)."""
    for g in grids:
        yield PreparedWarp(backend, backend.prepare(g))

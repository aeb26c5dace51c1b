"""Frame lists as short text: ``frame_ranges([10, 11, 12, 13, 14, 200]) == "10-14, 200"``."""

from __future__ import annotations

from collections.abc import Iterable


def frame_ranges(frames: Iterable[int], limit: int = 12) -> str:
    """Sorted, de-duplicated ``frames`` as comma-separated runs (``a-b`` for consecutive frames); after
    ``limit`` runs the rest is summarised as ``... (+k more frames)``."""
    idx = sorted({int(f) for f in frames})
    runs: list[tuple[int, int]] = []
    for f in idx:
        if runs and f == runs[-1][1] + 1:
            runs[-1] = (runs[-1][0], f)
        else:
            runs.append((f, f))
    text = [f"{a}-{b}" if b > a else f"{a}" for a, b in runs[:limit]]
    if len(runs) > limit:
        rest = sum(b - a + 1 for a, b in runs[limit:])
        text.append(f"... (+{rest} more frames)")
    return ", ".join(text)

"""Benchmark results -> the paper's Table 2 shape (method x stability / distortion / crop), plus the
ground-truth columns and frames per second, per category (the paper's Figure 6) and overall.

A *result* is one (clip, method) run as :mod:`fwstab.benchmark` stores it: ``{"clip", "category", "method",
"status": "ok" | "failed", "error", "metrics": {...}, "fps"}``; ``metrics`` is :func:`flat_metrics` of
:func:`fwstab.metrics.evaluate.evaluate_videos`' result. Means are over the clips a method succeeded on; a
method that failed on some clips says so (``failed`` count and the first error), one that failed on all is
a row marked failed -- never a silent gap.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

#: column -> (section, key) of evaluate_videos' result
METRICS: dict[str, tuple[str, str]] = {
    "stability": ("stability", "min"),
    "stability_mean": ("stability", "mean"),
    "distortion": ("distortion", "min"),
    "distortion_mean": ("distortion", "mean"),
    "cropping": ("cropping", "mean"),
    "failed_pairs": ("failed_pairs", "total"),
    "jitter_deg_s": ("ground_truth", "jitter_deg_s"),
    "input_jitter_deg_s": ("ground_truth", "input_jitter_deg_s"),
    "attenuation_db": ("ground_truth", "attenuation_db"),
    "deviation_deg": ("ground_truth", "deviation_deg"),
    "wobble_deg": ("ground_truth", "wobble_deg"),
}

#: table columns: (key, header, decimals)
COLUMNS: tuple[tuple[str, str, int], ...] = (
    ("stability", "stability", 3),
    ("stability_mean", "stab. (mean)", 3),
    ("distortion", "distortion", 3),
    ("distortion_mean", "dist. (mean)", 3),
    ("cropping", "crop", 3),
    ("failed_pairs", "failed pairs", 1),
    ("jitter_deg_s", "jitter (deg/s)", 1),
    ("attenuation_db", "atten. (dB)", 1),
    ("deviation_deg", "deviation (deg)", 2),
    ("wobble_deg", "RS wobble (deg)", 3),
    ("fps", "fps", 1),
)

#: SPEC 8: the paper's Table 2 (FWStab test set): stability / distortion / crop
PAPER_TABLE2: dict[str, tuple[float, float, float]] = {
    "YouTube stabilizer": (0.802, 0.940, 0.918),
    "MeshFlow": (0.810, 0.779, 0.548),
    "StabNet": (0.790, 0.672, 0.493),
    "DIFRINT": (0.764, 0.675, 1.000),
    "DUT": (0.804, 0.891, 0.688),
    "DeepFVS": (0.844, 0.913, 0.896),
    "Gyroflow": (0.718, 0.907, 0.920),
    "paper's method": (0.894, 0.935, 0.918),
}


def flat_metrics(res: dict[str, Any]) -> dict[str, float | None]:
    """The table's numbers from an :func:`~fwstab.metrics.evaluate.evaluate_videos` result (None: absent,
    e.g. ground truth on a real clip)."""
    out: dict[str, float | None] = {}
    for name, (sec, key) in METRICS.items():
        v = (res.get(sec) or {}).get(key) if isinstance(res.get(sec), dict) else None
        out[name] = float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None
    return out


def _mean(vals: Iterable[float | None]) -> float | None:
    v = [x for x in vals if x is not None and math.isfinite(x)]
    return float(np.mean(v)) if v else None


def _summarize(rs: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rs if r.get("status") == "ok"]
    bad = [r for r in rs if r.get("status") != "ok"]
    row: dict[str, Any] = {k: _mean(r["metrics"].get(k) for r in ok) for k in METRICS}
    row["fps"] = _mean(r.get("fps") for r in ok)
    if row.get("jitter_deg_s") is not None and ok:
        # attenuation of the mean jitter (the mean of per-clip dB is also kept as attenuation_db)
        j_in = _mean(r["metrics"].get("input_jitter_deg_s") for r in ok)
        j_out = max(row["jitter_deg_s"], 1e-9)
        row["attenuation_of_mean_db"] = 20 * math.log10(j_in / j_out) if j_in else None
    else:
        row["attenuation_of_mean_db"] = None
    row["clips"] = len(ok)
    row["failed"] = len(bad)
    row["errors"] = [f"{r['clip']}: {r.get('error')}" for r in bad]
    return row


def aggregate(results: list[dict[str, Any]], methods: list[str] | None = None) -> dict[str, Any]:
    """``{"methods": [...], "overall": {method: row}, "categories": {category: {method: row}}, "clips":
    [...]}`` with each row the means of :data:`METRICS` and ``fps``, ``clips`` (succeeded), ``failed``,
    ``errors``. ``methods``: the row order (default: first appearance)."""
    order = list(methods or [])
    for r in results:
        if r["method"] not in order:
            order.append(r["method"])
    by_m = {m: [r for r in results if r["method"] == m] for m in order}
    cats = sorted({r.get("category") or "unknown" for r in results})
    return {
        "methods": order,
        "overall": {m: _summarize(rs) for m, rs in by_m.items()},
        "categories": {
            c: {m: _summarize([r for r in rs if (r.get("category") or "unknown") == c]) for m, rs in by_m.items()}
            for c in cats
        },
        "clips": sorted({r["clip"] for r in results}),
    }


def _cell(row: dict[str, Any], key: str, decimals: int) -> str:
    v = row.get(key)
    if v is None:
        return "–"
    s = f"{v:.{decimals}f}"
    return s.lstrip("-") if float(s) == 0 else s  # no "-0.0"


def table_rows(agg: dict[str, Any], scope: dict[str, dict[str, Any]] | None = None) -> list[list[str]]:
    """The table as strings: one row per method (a failed one says so)."""
    scope = agg["overall"] if scope is None else scope
    rows = []
    for m in agg["methods"]:
        row = scope.get(m)
        if row is None:
            continue
        if row["clips"] == 0:
            err = row["errors"][0] if row["errors"] else "no result"
            rows.append([m, f"failed: {err}"] + [""] * (len(COLUMNS) - 1))
            continue
        name = m if not row["failed"] else f"{m} ({row['failed']} failed)"
        rows.append([name] + [_cell(row, k, d) for k, _, d in COLUMNS])
    return rows


def markdown_table(agg: dict[str, Any], scope: dict[str, dict[str, Any]] | None = None) -> str:
    head = ["method"] + [h for _, h, _ in COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in table_rows(agg, scope)]
    return "\n".join(lines)


def reference_table() -> str:
    """SPEC 8 / the paper's Table 2 as markdown (their FWStab test set, not ours)."""
    lines = ["| method (paper, FWStab test set) | stability | distortion | crop |", "|---|---|---|---|"]
    lines += [f"| {m} | {a:.3f} | {b:.3f} | {c:.3f} |" for m, (a, b, c) in PAPER_TABLE2.items()]
    return "\n".join(lines)


def category_table(agg: dict[str, Any], key: str = "stability", decimals: int = 3) -> str:
    """Method x category markdown table of one metric (the paper's Figure 6 as numbers)."""
    cats = list(agg["categories"])
    lines = ["| method | " + " | ".join(cats) + " |", "|" + "---|" * (len(cats) + 1)]
    for m in agg["methods"]:
        cells = [_cell(agg["categories"][c].get(m, {}), key, decimals) for c in cats]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def rich_table(agg: dict[str, Any], title: str) -> Any:
    """The overall rows as a ``rich.table.Table`` (for a console)."""
    from rich.table import Table

    t = Table(title=title)
    t.add_column("method")
    for _, h, _ in COLUMNS:
        t.add_column(h, justify="right")
    for r in table_rows(agg):
        t.add_row(*r)
    return t

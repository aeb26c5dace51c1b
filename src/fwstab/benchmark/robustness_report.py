"""The robustness report (:mod:`fwstab.benchmark.robustness`): ``<report_dir>/README.md`` (the tables, the command,
commit and machine they came from), ``results.json``, ``table.csv`` (one line per set, family, row and clip) and
``attenuation.png`` (the attenuation per family, one bar per row, one panel per set).

The tables, per set: (a) attenuation / deviation / crop per family and row; (b) each row's change against
clean (its attenuation on the faulted split minus on ``clean``, paired by clip) with the best row of each family
against the ``target_loss_db`` target; (c), (d) the ``comparisons`` (row minus row, paired by clip: the model
against its prior, the model against ``gyroflow_default``); (e) the sync's error and the repaired spans of
``sync_rows``, and each ``@ sync=truth`` row against its ``sync=auto`` twin; (f) for each of ``oracles`` the
ground-truth bound on that row's real camera and crop (what any path could still gain there, beside what the
comparisons' rows gained); the failed clips with their errors.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from fwstab.io.atomic import write_text_atomic

TRUTH = " @ sync=truth"  # the name suffix of a row planned on the true clock (fwstab.benchmark.robustness)
ORACLE = " oracle"  # ... of the ground-truth bound on a row's real camera and crop (fwstab.benchmark.robustness)

#: the CSV's score columns
CSV_KEYS = ("attenuation_db", "deviation_deg", "crop", "jitter_deg_s", "input_jitter_deg_s", "zoom_max", "sync_ms")
CSV_KEYS += ("repaired_spans", "frames")


def _ok(rs: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    return {r["clip"]: r for r in rs if "error" not in r}


def mean_cell(row: dict[str, Any], key: str, digits: int = 2) -> str:
    """The row's mean of ``key`` over the clips it ran on, with ``(n failed)`` where it failed on some."""
    failed = sum("error" in c for c in row["clips"])
    v = row["mean"].get(key)
    txt = "–" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"
    return txt + (f" ({failed} failed)" if failed else "")


def paired(a: list[dict[str, Any]], b: list[dict[str, Any]], key: str) -> tuple[float, int]:
    """``(mean of a - b, clips)`` over the clips both ran on (NaN, 0 when none)."""
    oa, ob = _ok(a), _ok(b)
    d = [oa[c][key] - ob[c][key] for c in oa if c in ob and math.isfinite(oa[c][key]) and math.isfinite(ob[c][key])]
    return (float(np.mean(d)), len(d)) if d else (math.nan, 0)


def _md(header: list[str], body: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header), *("| " + " | ".join(r) + " |" for r in body)]


def _f(v: float, digits: int = 2, sign: bool = False) -> str:
    return "–" if not math.isfinite(v) else f"{v:+.{digits}f}" if sign else f"{v:.{digits}f}"


def score_tables(fams: dict[str, Any], rows: list[str]) -> list[str]:
    """(a): one table per score, family x row."""
    out = []
    for key, title, digits in (
        ("attenuation_db", "Attenuation (dB, higher is better)", 2),
        ("deviation_deg", "Deviation from the intended path (deg RMS, lower is better)", 2),
        ("crop", "Crop (mean 1/zoom, higher keeps more)", 3),
    ):
        body = [[f, *(mean_cell(res["rows"][r], key, digits) for r in rows)] for f, res in fams.items()]
        out += [f"**{title}**", "", *_md(["family", *rows], body), ""]
    return out


def best_row(res: dict[str, Any], rows: list[str]) -> str | None:
    """The row of the highest mean attenuation on a family's split (``@ sync=truth`` and oracle rows left out:
    no recording has the truth); None when none ran."""
    means = {r: res["rows"][r]["mean"].get("attenuation_db", math.nan) for r in rows if not r.endswith((TRUTH, ORACLE))}
    means = {r: v for r, v in means.items() if math.isfinite(v)}
    return max(means, key=means.get) if means else None


def best_change(fams: dict[str, Any], fam: str, rows: list[str], clean: str) -> tuple[str, float, float] | None:
    """``(best row, its own change against clean, its attenuation minus the clean split's best row's)`` (dB,
    paired by clip), or None when no row ran on the family."""
    best, top = best_row(fams[fam], rows), best_row(fams[clean], rows)
    if best is None or top is None:
        return None
    got = fams[fam]["rows"][best]["clips"]
    own = paired(got, fams[clean]["rows"][best]["clips"], "attenuation_db")[0]
    return best, own, paired(got, fams[clean]["rows"][top]["clips"], "attenuation_db")[0]


def loss_table(fams: dict[str, Any], rows: list[str], clean: str, target: float) -> list[str]:
    """(b): each row's attenuation on the family minus on ``clean`` (paired), and the best row's."""
    if clean not in fams:
        return [f"(no `{clean}` family in this run: no loss against clean)", ""]
    base = fams[clean]["rows"]
    top = best_row(fams[clean], rows)
    head = ["family", *rows, "best row (atten dB)", "its own change", f"minus `{top}` on clean"]
    head.append(f"target {-target:g} dB")
    body = []
    for fam, res in fams.items():
        if fam == clean:
            continue
        cells = [_f(paired(res["rows"][r]["clips"], base[r]["clips"], "attenuation_db")[0], sign=True) for r in rows]
        got = best_change(fams, fam, rows, clean)
        if got is None:
            body.append([fam, *cells, "–", "–", "–", "–"])
            continue
        best, own, vs = got
        met = "met" if vs >= -target else f"missed by {-vs - target:.2f} dB"
        mean = res["rows"][best]["mean"]["attenuation_db"]
        body.append([fam, *cells, f"{best} ({mean:.2f})", _f(own, sign=True), _f(vs, sign=True), met])
    return [*_md(head, body), ""]


def comparison_table(fams: dict[str, Any], a: str, b: str) -> list[str]:
    """(c), (d): row ``a`` minus row ``b`` per family (paired): attenuation, deviation, crop."""
    head = ["family", "clips", "atten dB", "deviation deg", "crop"]
    body = []
    for fam, res in fams.items():
        ra, rb = res["rows"][a]["clips"], res["rows"][b]["clips"]
        (da, n), (dd, _), (dc, _) = (paired(ra, rb, k) for k in ("attenuation_db", "deviation_deg", "crop"))
        body.append([fam, str(n), _f(da, sign=True), _f(dd, sign=True), _f(dc, 3, sign=True)])
    return [*_md(head, body), ""]


def sync_table(fams: dict[str, Any], rows: list[str], show: list[str]) -> list[str]:
    """(e): per family the sync's RMS error (ms) and the repaired spans per clip of the rows ``show``, and each
    ``@ sync=truth`` row's attenuation minus its ``sync=auto`` twin's (paired: the sync's share of the loss)."""
    show = [r for r in show if r in rows]
    twins = [(r, r[: -len(TRUTH)]) for r in rows if r.endswith(TRUTH) and r[: -len(TRUTH)] in rows]
    head = ["family", *(f"{r}: sync ms / spans" for r in show), *(f"`{r}` minus `{a}` dB" for r, a in twins)]
    body = []
    for fam, res in fams.items():
        cells = []
        for r in show:
            m = res["rows"][r]["mean"]
            cells.append(f"{_f(m.get('sync_ms', math.nan), 2)} / {_f(m.get('repaired_spans', math.nan), 1)}")
        for r, a in twins:
            cells.append(_f(paired(res["rows"][r]["clips"], res["rows"][a]["clips"], "attenuation_db")[0], sign=True))
        body.append([fam, *cells])
    return [*_md(head, body), ""]


def oracle_table(fams: dict[str, Any], row: str, others: list[str]) -> list[str]:
    """(f): per family ``row``'s attenuation, its oracle's, the oracle minus the row (paired: what any path could
    still gain on that real camera and crop), the budget and the frames no path holds, and each of ``others``
    minus ``row`` (what that path did gain)."""
    o = row + ORACLE
    head = ["family", "clips", f"`{row}` dB", "oracle dB", f"oracle minus `{row}`", "budget zoom", "unheld frames"]
    head += [f"`{a}` minus `{row}`" for a in others]
    body = []
    for fam, res in fams.items():
        got, base = res["rows"][o], res["rows"][row]
        gain, n = paired(got["clips"], base["clips"], "attenuation_db")
        unheld = sum(int(c.get("unheld", 0)) for c in got["clips"] if "error" not in c)
        cells = [fam, str(n), mean_cell(base, "attenuation_db"), mean_cell(got, "attenuation_db")]
        cells += [_f(gain, sign=True), mean_cell(got, "max_zoom", 3), str(unheld)]
        cells += [_f(paired(res["rows"][a]["clips"], base["clips"], "attenuation_db")[0], sign=True) for a in others]
        body.append(cells)
    return [*_md(head, body), ""]


ORACLE_TEXT = (
    "The best ground-truth attenuation any virtual path reaches on `{row}`'s real camera (its sync and repair) "
    "inside a crop budget of `{row}`'s own largest zoom on each clip: the optimal path against the true intended "
    "path under the crop constraints, re-linearised {it} times (`fwstab benchmark oracle`'s solve). It bounds "
    "every path with that real camera and crop, the network's included, so `oracle minus {row}` is what the "
    "budget leaves any path to gain; frames no path holds take the slack (counted). The oracle knows the intended "
    "motion: where the crop does not bind it removes the jitter entirely (the tens of dB here), so a large "
    "figure says the crop is not what limits a path, and a small one that it is; what a path can infer of the "
    "intended motion from the real camera and the video is the limit this table cannot show."
)


def summary(fams: dict[str, Any], rows: list[str], clean: str, target: float) -> list[str]:
    """The lines under a set's title: where the best row met the loss target, and the failed clips."""
    out = []
    if clean in fams:
        met, missed = [], []
        for fam in fams:
            got = None if fam == clean else best_change(fams, fam, rows, clean)
            if got is not None:
                (met if got[2] >= -target else missed).append(f"{fam} ({got[0]} {got[2]:+.2f} dB)")
        top = best_row(fams[clean], rows)
        out.append(
            f"- the best row of a family within {target:g} dB of the best on `{clean}` (`{top}`): {len(met)} of "
            f"{len(met) + len(missed)} families; missed in: {', '.join(missed) or 'none'}"
        )
    n = sum(len(r["clips"]) for res in fams.values() for r in res["rows"].values())
    bad = sum("error" in c for res in fams.values() for r in res["rows"].values() for c in r["clips"])
    out.append(f"- failed: {bad} of {n} row-clip plans (listed at the end of the set)")
    return [*out, ""]


def failures(fams: dict[str, Any]) -> list[str]:
    """One line per family, clip and error: the rows that failed with it."""
    by: dict[tuple[str, str, str], list[str]] = {}
    for fam, res in fams.items():
        for row, r in res["rows"].items():
            for c in r["clips"]:
                if "error" in c:
                    by.setdefault((fam, c["clip"], c["error"]), []).append(row)
    return [f"- {fam} / {clip} / {', '.join(f'`{r}`' for r in rows)}: {err}" for (fam, clip, err), rows in by.items()]


def figure(results: dict[str, Any]):
    """Attenuation per family (x), one bar per row, one panel per set (the oracles left out: their tens of dB
    above every row would flatten the bars; table (f) has them)."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    sets = list(results["sets"].items())
    rows = [r for r in results["rows"] if not r.endswith(ORACLE)]
    fig = Figure(figsize=(max(9.0, 1.1 * max(len(f) for _, f in sets)), 4.2 * len(sets)))
    axes = np.atleast_1d(fig.subplots(len(sets), 1, squeeze=False)[:, 0])
    cmap = colormaps["tab20" if len(rows) > 10 else "tab10"]
    width, colors = 0.8 / len(rows), [cmap(i % cmap.N) for i in range(len(rows))]
    for ax, (name, fams) in zip(axes, sets, strict=True):
        x = np.arange(len(fams))
        for i, r in enumerate(rows):
            v = [_att(res, r) for res in fams.values()]
            ax.bar(x + (i - (len(rows) - 1) / 2) * width, v, width, label=r, color=colors[i])
        ax.set_xticks(x, list(fams), rotation=30, ha="right")
        ax.set_ylabel("attenuation dB")
        ax.set_title(f"{name}: ground-truth attenuation per fault family")
        ax.grid(axis="y", alpha=0.3)
        top = max([v for res in fams.values() for r in rows if (v := _att(res, r)) == v] or [1.0])
        ax.set_ylim(top=1.3 * top)  # room for the legend above the bars
        ax.legend(fontsize=7, ncol=4, loc="upper center")
    fig.tight_layout()
    return fig


def _att(res: dict[str, Any], row: str) -> float:
    return float(res["rows"][row]["mean"].get("attenuation_db", np.nan))


def table_csv(results: dict[str, Any]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["set", "family", "row", "clip", "category", *CSV_KEYS, "error"])
    for s, fams in results["sets"].items():
        for fam, res in fams.items():
            for row, r in res["rows"].items():
                for c in r["clips"]:
                    vals = ["" if c.get(k) is None else c[k] for k in CSV_KEYS]
                    w.writerow([s, fam, row, c["clip"], c.get("category", ""), *vals, c.get("error", "")])
    return buf.getvalue()


def command() -> str:
    from fwstab.benchmark.report import command as report_command

    return report_command("fwstab benchmark robustness")


ROW_TEXT = (
    "Every row is planned as `fwstab stabilize` plans it (horizon lock, zoom guard, zoom limit), without "
    "rendering, after the run's sync (`sync=auto`: the whole-flight estimate) and gyro repair (`repair=auto` "
    "unless the row says `repair=off`: the gyro trusted); `model prior` is the same checkpoint with its network "
    "zeroed (its classical prior alone); `@ sync=truth` rows put the IMU on the clip's true clock (the fault "
    "truth's time map) instead of the estimate, so their difference to the same row is the sync's share."
)
SCORE_TEXT = (
    "Scores (mean over clips): ground-truth attenuation (dB) of the output's jitter against the input's, "
    "deviation (deg RMS) of the output camera from the intended path, crop (mean 1/zoom); sync ms: RMS over "
    "the frames of the true video time of the IMU sample the sync puts at each, minus the frame's; spans: gyro "
    "spans repaired per clip. "
    "Differences are paired by clip (the same flight in every family of a set)."
)


def markdown(cfg: DictConfig, results: dict[str, Any]) -> str:
    from fwstab.benchmark.report import git_commit

    rows, show = results["rows"], [str(r) for r in cfg.sync_rows or []]
    commits = sorted(
        {
            str(c)
            for f in results["sets"].values()
            for res in f.values()
            for c in res.get("commits", [res.get("commit")])
        }
    )
    secs = sum(res.get("seconds", 0.0) for f in results["sets"].values() for res in f.values())
    lines = [
        "# Robustness: every fault family against the methods (path-level ground truth)",
        "",
        f"Regenerate with `{cfg.get('regenerate') or command()}`; this one came from `{command()}`.",
        "",
        f"- family runs computed at commit(s) {', '.join(f'`{c}`' for c in commits)}, "
        f"{secs / 60:.0f} min of scoring in all",
        f"- report written at commit `{git_commit()}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on "
        f"{platform.machine()} with {os.cpu_count()} CPU cores",
        f"- rows: {', '.join(f'`{r}`' for r in rows)}",
        f"- {ROW_TEXT}",
        f"- {SCORE_TEXT}",
        "",
    ]
    fig_ok = "attenuation.png" in results.get("figures", [])
    for name, fams in results["sets"].items():
        ds = cfg.datasets[name]
        first = next(iter(fams.values()), {})
        over = " ".join(map(str, ds.overrides or []))
        lines += [
            f"## Set `{name}`",
            "",
            f"Data: `fwstab synthesize {over} synth/faults=<family> out={ds.root} name={ds.name}` (`{{family}}`: "
            "the family), split "
            f"`{cfg.split}`, {len(first.get('clips', []))} clips per family ({', '.join(first.get('clips', []))}); "
            f"families: {', '.join(fams)}.",
            "",
            *summary(fams, rows, str(cfg.clean), float(cfg.target_loss_db)),
            "### (a) Scores per family and row",
            "",
            *score_tables(fams, rows),
            "### (b) Change against clean (dB: the faulted split's attenuation minus the clean one's)",
            "",
            "Negative: lost. The best row is the highest mean attenuation on the faulted split (`@ sync=truth` "
            "rows excluded: no recording has the truth); its own change, and its attenuation minus the best row's on "
            f"the clean split: the target is at most {cfg.target_loss_db:g} dB lost there.",
            "",
            *loss_table(fams, rows, str(cfg.clean), float(cfg.target_loss_db)),
        ]
        for k, (a, b) in enumerate(cfg.comparisons or []):
            if a in rows and b in rows:
                lines += [f"### ({chr(ord('c') + k)}) `{a}` minus `{b}`", "", *comparison_table(fams, a, b)]
        lines += ["### (e) Sync error, repaired spans, the sync's share", "", *sync_table(fams, rows, show)]
        for k, o in enumerate(r for r in rows if r.endswith(ORACLE)):
            row = o[: -len(ORACLE)]
            others = [a for a, b in cfg.comparisons or [] if b == row and a in rows]
            text = ORACLE_TEXT.format(row=row, it=int(cfg.oracle_iterations))
            lines += [f"### ({chr(ord('f') + k)}) What any path could still gain on `{row}`", "", text, ""]
            lines += oracle_table(fams, row, others)
        failed = failures(fams)
        lines += ["### Failed clips", "", *(failed or ["none"]), ""]
    if fig_ok:
        lines += ["## Figure", "", "![attenuation per family](attenuation.png)", ""]
    public = OmegaConf.to_container(cfg, resolve=True)
    public.pop("hydra", None)
    lines += ["## Configuration", "", "```yaml", OmegaConf.to_yaml(OmegaConf.create(public)).strip(), "```", ""]
    return "\n".join(lines)


def write_report(cfg: DictConfig, results: dict[str, Any]) -> Path:
    """The report's files under ``cfg.report_dir`` (module docstring); returns the README's path."""
    from fwstab.metrics import figures as F

    out = Path(str(cfg.report_dir))
    out.mkdir(parents=True, exist_ok=True)
    results["figures"] = []
    if any(results["sets"].values()):
        F.save(figure(results), out / "attenuation.png")
        results["figures"].append("attenuation.png")
    results["command"] = command()
    write_text_atomic(out / "results.json", json.dumps(results, indent=1, default=str) + "\n")
    write_text_atomic(out / "table.csv", table_csv(results))
    readme = out / "README.md"
    write_text_atomic(readme, markdown(cfg, results))
    print(f"report: {readme}")
    return readme

"""``fwstab evaluate input=<original> output=<stabilized> [path=<virtual path .npz>] [json=<file>]``.

Prints the paper's metrics (SPEC 7) -- stability (the paper's min of the translation and rotation ratios,
and their mean), distortion (min and mean), cropping (mean), the number of frame pairs whose homography
failed -- and, when the input is a synthetic clip (or ``gt=`` names one) and the stabilizer's virtual path
is known (``path=``, or ``<output stem>.path.npz`` beside the output), the ground-truth metrics: residual
jitter (deg/s), its attenuation against the input (dB), RMS deviation from the intended path (deg) and the
residual rolling-shutter wobble (deg). A rich table on stdout and a JSON file (written atomically).
See :mod:`fwstab.metrics.evaluate` for the definitions, frame pairing and speed, and
:mod:`fwstab.metrics.features` for the features and their cache.

Examples::

    fwstab evaluate input=data/synth-small/clips/test-000-architecture output=arch.mp4
    fwstab evaluate input=flight.mp4 output=flight-stab.mp4 json=flight-stab.json
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from fwstab.apps.hydra_app import hydra_app
from fwstab.config import to_dataclass
from fwstab.errors import InputError
from fwstab.io.atomic import write_text_atomic
from fwstab.io.safety import check_not_inputs, inputs_in_folder
from fwstab.metrics.evaluate import evaluate_videos
from fwstab.metrics.features import FeatureConfig
from fwstab.utils.progress import progress_bar


def json_path(cfg_json: Any, output: Path) -> Path | None:
    """``json=``: a path, ``false`` (none), or null (``<output stem>.metrics.json`` beside the output)."""
    if cfg_json is False or (isinstance(cfg_json, str) and cfg_json.lower() in ("false", "none", "")):
        return None
    if cfg_json is None:
        return output.with_name(f"{output.stem}.metrics.json")
    return Path(str(cfg_json))


def evaluate(cfg: DictConfig) -> dict[str, Any]:
    """Evaluate ``cfg.output`` against ``cfg.input`` (see ``conf/evaluate.yaml``); returns the metrics dict."""
    for key in ("input", "output"):
        if OmegaConf.is_missing(cfg, key) or cfg[key] in (None, ""):
            raise InputError(None, f"{key}=<path> is required")
    fcfg = to_dataclass(FeatureConfig, cfg.features, "features")
    output = Path(str(cfg.output))
    out_json = json_path(cfg.json, output)
    inputs = [output, *(Path(str(p)) for p in (cfg.path,) if p)]
    for p in (cfg.input, cfg.gt):
        if p:
            inputs += inputs_in_folder(p) if Path(str(p)).is_dir() else [Path(str(p))]
    check_not_inputs([out_json], inputs)  # before the slow part
    with progress_bar(f"evaluating {output.name}", None) as advance:
        res = evaluate_videos(str(cfg.input), output, fcfg, cfg.gt, cfg.path, advance)
    if out_json is not None:
        write_text_atomic(out_json, json.dumps(res, indent=2) + "\n")
        res["json"] = str(out_json)
    print_table(res)
    return res


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def print_table(res: dict[str, Any]) -> None:
    """The scores as a table: the output's, and the input's own where the metric applies to one video (its
    stability and frame-to-frame motion; the ground truth's input columns), so the gain shows."""
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"{res['output']} vs {res['input']}")
    for name, just in (("metric", "left"), ("output", "right"), ("input", "right"), ("detail", "left")):
        t.add_column(name, justify=just)  # type: ignore[arg-type]
    s, d, c, f = res["stability"], res["distortion"], res["cropping"], res["failed_pairs"]
    own = res.get("input_scores") or {}
    own_s = own.get("stability") or {}
    t.add_row(
        "stability (paper: min)",
        _fmt(s["min"]),
        _fmt(own_s.get("min")),
        f"translation {_fmt(s['translation'])}, rotation {_fmt(s['rotation'])}",
    )
    t.add_row("stability (mean)", _fmt(s["mean"]), _fmt(own_s.get("mean")), "DIFRINT / ModelScope average")
    t.add_row(
        "motion (px / frame)", _fmt(res.get("motion_px"), 2), _fmt(own.get("motion_px"), 2), "median corner shift"
    )
    t.add_row("distortion (min)", _fmt(d["min"]), "", f"mean {_fmt(d['mean'])}")
    t.add_row("cropping (mean)", _fmt(c["mean"]), "", f"min {_fmt(c['min'])}")
    t.add_row(
        "failed pairs",
        str(f["total"]),
        "",
        f"input->output {f['input_output']['count']}/"
        f"{f['input_output']['of']}, consecutive {f['consecutive']['count']}/{f['consecutive']['of']}",
    )
    g = res.get("ground_truth")
    if g:
        t.add_row("jitter (deg/s)", _fmt(g["jitter_deg_s"]), _fmt(g["input_jitter_deg_s"]), "vs the intended path")
        t.add_row("attenuation (dB)", _fmt(g["attenuation_db"], 2), "", "of the input's jitter")
        t.add_row(
            "deviation (deg)",
            _fmt(g["deviation_deg"]),
            _fmt(g["input_deviation_deg"]),
            f"alignment {g['alignment']}",
        )
        t.add_row(
            "RS wobble (deg)",
            _fmt(g["wobble_deg"]),
            _fmt(g["input_wobble_deg"]),
            f"max {_fmt(g['wobble_max_deg'])} (input {_fmt(g['input_wobble_max_deg'])})",
        )
    ev = res["eval_size"]
    t.add_row(
        "frames",
        str(res["frames"]["paired"]),
        "",
        f"input {res['frames']['input']}, output "
        f"{res['frames']['output']}; eval {ev['input'][0]}x{ev['input'][1]} / {ev['output'][0]}x"
        f"{ev['output'][1]}",
    )
    t.add_row(
        "seconds",
        _fmt(res["seconds"]["total"], 1),
        "",
        "input features "
        + ("cached" if res["input_features_cached"] else f"{_fmt(res['seconds']['input_features'], 1)} s"),
    )
    con = Console(width=150)
    con.print(t)
    for n in res.get("notes", []):
        con.print(f"note: {n}", markup=False, highlight=False)
    if res.get("json"):
        con.print(f"wrote {res['json']}", markup=False, highlight=False)


main = hydra_app("evaluate")(evaluate)

if __name__ == "__main__":
    main()

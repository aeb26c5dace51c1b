"""Shared by the hostile-input tests: the in-process app runner, the workspace snapshot, the
workspace fixture's layout and the case registry."""

from __future__ import annotations

import hashlib
import io
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from _shared import lens_json
from fwstab.apps.hydra_app import check_overrides, compose_config
from fwstab.data.clip import read_imu_csv
from fwstab.errors import cli_errors
from fwstab.io.gcsv import write_gcsv
from fwstab.utils.console import console_logging
from fwstab.weights import shipped_checkpoint

W, H, FPS, N = 640, 360, 30.0, 15


def _app(name: str) -> Callable:
    if name == "stabilize":
        from fwstab.apps.stabilize import stabilize as fn
    elif name == "import":
        from fwstab.apps.import_recording import run_import as fn
    elif name == "prepare":
        from fwstab.apps.prepare import prepare as fn
    elif name == "evaluate":
        from fwstab.apps.evaluate import evaluate as fn
    elif name == "train":
        from fwstab.apps.train import train as fn
    elif name == "sync":
        from fwstab.apps.sync import sync as fn
    elif name == "export_weights":
        from fwstab.apps.export_weights import export_weights as fn
    elif name == "lens":
        from fwstab.apps.lens import lens as fn
    else:
        raise KeyError(name)
    return fn


def run_app(name: str, overrides: list[str], capsys) -> tuple[int, str]:
    """``(exit status, stderr)`` of ``python -m fwstab.<name> <overrides>``, in-process."""
    problem = check_overrides(name, overrides)
    if problem is not None:
        return 2, f"error: {problem}\n"
    cfg = compose_config(name, overrides)
    try:
        with console_logging(), cli_errors():
            _app(name)(cfg)
    except SystemExit as e:
        return int(e.code), capsys.readouterr().err
    return 0, capsys.readouterr().err


def snapshot(root: Path) -> dict[str, str]:
    """Every entry under ``root``: file -> sha256, folder -> 'dir', link -> its target."""
    out = {}
    for dirpath, dirs, files in os.walk(root):
        for d in dirs:
            p = Path(dirpath) / d
            out[str(p.relative_to(root))] = f"link:{os.readlink(p)}" if p.is_symlink() else "dir"
        for f in files:
            p = Path(dirpath) / f
            if p.is_symlink():
                out[str(p.relative_to(root))] = f"link:{os.readlink(p)}"
            else:
                out[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


@dataclass
class Ws:
    """One test's workspace: a clip folder, a dataset holding a copy of it, a bare video + logs + lens."""

    root: Path
    clip: Path  # ws/clip
    ds: Path  # ws/ds (dataset.yaml, clips/c0)
    video: Path  # ws/bare/video.mp4
    gcsv: Path  # ws/bare/gyro.gcsv (its IMU clock = the video's)
    csv: Path  # ws/bare/imu.csv
    lens: Path  # ws/bare/lens.json

    @property
    def out(self) -> Path:
        return self.root / "out" / "o.mp4"


def _lens_json(clip: Path) -> dict:
    return lens_json(clip, readout_ms=10.01)


def make_ws(base_clip: Path, tmp_path: Path) -> Ws:
    import json

    root = tmp_path / "ws"
    clip = Path(shutil.copytree(base_clip, root / "clip"))
    ds = root / "ds"
    shutil.copytree(base_clip, ds / "clips" / "c0")
    (ds / "dataset.yaml").write_text(yaml.safe_dump({"name": "ds", "clips": [{"id": "c0", "split": "train"}]}))
    bare = root / "bare"
    bare.mkdir()
    video = bare / "video.mp4"
    shutil.copy2(clip / "video.mp4", video)
    imu = read_imu_csv(clip / "imu.csv")
    gcsv = write_gcsv(bare / "gyro.gcsv", imu, "XYZ", gscale=1e-4, ascale=1e-3)
    csv = bare / "imu.csv"
    shutil.copy2(clip / "imu.csv", csv)
    lens = bare / "lens.json"
    lens.write_text(json.dumps(_lens_json(clip)))
    (root / "out").mkdir()
    return Ws(root, clip, ds, video, gcsv, csv, lens)


def _stab(ws: Ws, *extra: str) -> list[str]:
    return [f"input={ws.clip}", f"out={ws.out}", "time_offset=0", "path_plot=false", *extra]


def _bare(ws: Ws, *extra: str) -> list[str]:
    return [f"input={ws.video}", f"imu={ws.gcsv}", f"lens={ws.lens}", f"out={ws.out}", "time_offset=0", *extra]


def _set_ids(ws: Ws, ids: list) -> None:
    (ws.ds / "dataset.yaml").write_text(yaml.safe_dump({"name": "ds", "clips": [{"id": i} for i in ids]}))


def _imu_rows(ws: Ws, fn: Callable[[np.ndarray], np.ndarray], path: Path | None = None) -> None:
    p = path or (ws.clip / "imu.csv")
    lines = p.read_text().splitlines()
    data = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
    data = fn(data.copy())
    np.savetxt(p, data, delimiter=",", header=lines[0], comments="", fmt="%.9g")


def _crafted_ckpt(ws: Ws, change: Callable[[dict], None]) -> Path:
    ck = torch.load(shipped_checkpoint(), map_location="cpu", weights_only=True)
    change(ck["hyper_parameters"])
    p = ws.root / "bare" / "crafted.ckpt"
    torch.save(ck, p)
    return p


def _set(path: str, value) -> Callable[[dict], None]:
    def change(h: dict) -> None:
        node = h
        keys = path.split(".")
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value

    return change


VICTIM = "victim.txt"  # a file of the user's that a crafted checkpoint tries to truncate / write


def _ckpt_case(change_of: Callable[[Ws], Callable[[dict], None]]):
    def build(ws: Ws):
        p = _crafted_ckpt(ws, change_of(ws))
        return "stabilize", _stab(ws, "method=model", f"method.checkpoint={p}"), p.name

    return build


def _victim(ws: Ws) -> str:
    v = ws.root / VICTIM
    if not v.exists():
        v.write_text("the user's data\n")
    return str(v)


# Each case: ws -> (app, overrides, a name the error line must contain). Optional setup inside the builder
# (damaging a copy in the workspace) happens before the snapshot.
Case = Callable[[Ws], tuple[str, list[str], str]]


def registrar(cases: dict[str, Case]) -> Callable[[str], Callable[[Case], Case]]:
    def case(name: str) -> Callable[[Case], Case]:
        def deco(fn: Case) -> Case:
            cases[name] = fn
            return fn

        return deco

    return case


def check_case(case: Case, name: str, ws: Ws, capsys, monkeypatch) -> None:
    """Run one case and assert the contract (module docstring of the test files)."""
    if name == "out_in_read_only_folder" and os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    monkeypatch.chdir(ws.root / "out")  # anything written to the working folder would show in the snapshot
    app, overrides, mention = case(ws)
    before = snapshot(ws.root)
    capsys.readouterr()
    code, err = run_app(app, overrides, capsys)
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("warning:")]
    assert code == 2, f"exit {code}, stderr: {err[-2000:]}"
    assert len(lines) == 1 and lines[0].startswith("error:"), err[-2000:]
    assert mention in lines[0], lines[0]
    after = snapshot(ws.root)
    assert after == before, {
        k: (before.get(k), after.get(k)) for k in set(before) | set(after) if before.get(k) != after.get(k)
    }
    assert "Traceback" not in err
    assert not (ws.root / "pwned").exists() and not (ws.root / "evil.txt").exists()

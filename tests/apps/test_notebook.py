"""The walkthrough notebook runs top to bottom (slow: a few minutes on CPU)."""

from __future__ import annotations

import pytest

from _shared import REPO

NOTEBOOK = REPO / "notebooks" / "walkthrough.ipynb"


@pytest.mark.slow
def test_walkthrough_notebook_runs(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("FWSTAB_NOTEBOOK_WORK", str(tmp_path / "work"))
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbclient.NotebookClient(
        nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOK.parent)}}
    ).execute()
    out = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "walkthrough done in" in out
    for f in ("imu.png", "trajectories.png", "frames.png"):
        assert (tmp_path / "work" / f).stat().st_size > 10_000
    assert (tmp_path / "work" / "train" / "checkpoints" / "last.ckpt").is_file()

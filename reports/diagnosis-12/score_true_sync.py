"""score.py with every clip's sync offset replaced by the synthetic clip's true one (gt/info.yaml
time_offset_s), for the classical paths and the model alike (PreparedClip.sync patched): how much of the
ground-truth gap is the sync estimate's error (issue #12, session 6; validation sets only).

    PYTHONPATH=src python reports/diagnosis-12/score_true_sync.py <score.py arguments>
"""
import runpy
import sys
from pathlib import Path

import yaml

from fwstab.motion.prepare import PreparedClip

_orig = PreparedClip.sync


def _true_sync(self):
    est = _orig(self)
    clip_dir = None
    root = Path(self.dir) if hasattr(self, "dir") else None
    for cand in (root.parent.parent.parent / "clips" / root.name,) if root else ():
        if (cand / "gt" / "info.yaml").exists():
            clip_dir = cand
    if clip_dir is None or not est:
        raise RuntimeError(f"no ground-truth clip for {self}")
    return {**est, "offset": float(yaml.safe_load((clip_dir / "gt" / "info.yaml").read_text())["time_offset_s"])}


PreparedClip.sync = _true_sync
sys.argv = ["score.py", *sys.argv[1:]]
runpy.run_path(str(Path(__file__).with_name("score.py")), run_name="__main__")

"""A validation set drawn like the benchmark's test split (issue #12, session 6): the benchmark's synthesis
settings (640x360 ``synth/video=medium``, crf 18, 4 s, the same flight / scene / IMU configs) but another seed
and the ``val`` split, so no test clip is reproduced (per-clip seeds depend on (seed, split, index)).
Written to gen/synth-vt (outside data/), its val clips prepared with the training's motion settings.

    PYTHONPATH=src python reports/diagnosis-12/make_valt.py [N=10] [SEED=300] [OUT=gen/synth-vt]
"""

import sys

from hydra import compose, initialize_config_module

from fwstab.data.dataset import Dataset
from fwstab.prepare import prepare_dataset
from fwstab.synthesize import ensure_synthesized

n = int(sys.argv[1]) if len(sys.argv) > 1 else 10
seed = int(sys.argv[2]) if len(sys.argv) > 2 else 300
out = sys.argv[3] if len(sys.argv) > 3 else "gen/synth-vt"
with initialize_config_module("fwstab.conf", version_base="1.3"):
    cfg = compose(
        "train",
        overrides=[
            "synth/video=medium",
            "synth.video.duration_s=4.0",
            f"default_data.out={out}",
            f"default_data.name={out.split('/')[-1]}",
            f"default_data.seed={seed}",
            "default_data.splits.train=0",
            f"default_data.splits.val={n}",
            "default_data.splits.test=0",
        ],
    )
root = ensure_synthesized(cfg.default_data, cfg.synth)
print(prepare_dataset(root, cfg.motion, clips=Dataset.load(root).ids("val")))

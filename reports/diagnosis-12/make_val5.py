"""A wider validation set for the clip-level scores: the embedded default's 8 training clips (identical: the
per-clip seeds depend only on (seed, split, index)) with 5 val clips, one per category (the default has 2:
architecture, sky), written to data/synth-v5; only its val clips are prepared (the training's motion
settings), the training itself stays on data/synth-train."""

from hydra import compose, initialize_config_module

from fwstab.data.dataset import Dataset
from fwstab.prepare import prepare_dataset
from fwstab.synthesize import ensure_synthesized

with initialize_config_module("fwstab.conf", version_base="1.3"):
    cfg = compose(
        "train",
        overrides=[
            "default_data.out=data/synth-v5",
            "default_data.name=synth-v5",
            "default_data.splits.val=5",
            "default_data.splits.test=0",
        ],
    )
root = ensure_synthesized(cfg.default_data, cfg.synth)
print(prepare_dataset(root, cfg.motion, clips=Dataset.load(root).ids("val")))

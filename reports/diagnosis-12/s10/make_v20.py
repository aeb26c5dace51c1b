"""data/synth-v20 (the diagnosis's 20 validation flights, 4 per category, 320x180): the embedded default's
generator with 20 val clips and no train/test clips (per-clip seeds depend only on (seed, split, index), so its
first 5 val clips are val5's). Unprepared: score.py's checkpoints prepare it with their own motion settings."""

from hydra import compose, initialize_config_module

from fwstab.synthesize import ensure_synthesized

with initialize_config_module("fwstab.conf", version_base="1.3"):
    cfg = compose(
        "train",
        overrides=[
            "default_data.out=data/synth-v20",
            "default_data.name=synth-v20",
            "default_data.splits={train: 0, val: 20, test: 0}",
        ],
    )
print(ensure_synthesized(cfg.default_data, cfg.synth))

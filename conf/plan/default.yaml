# @package _global_
# The clips of a plain `fwstab synthesize`: 160x90 (synth/video), 15 clips over the five categories.
name: synth-small
seed: 0                    # every clip's seed derives from this one
splits: {train: 8, val: 2, test: 5}
categories: [architecture, sky, open_space, pan, roll]

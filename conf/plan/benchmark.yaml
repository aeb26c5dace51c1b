# @package _global_
# The clips of fwstab benchmark's embedded test split (conf/benchmark.yaml: default_data and its synth
# settings): same seeds, so the same flights, scenes and objects, clip for clip. With synth/faults=<family> this
# is that split with the faults added (tests/synth/test_faults.py checks the two configs agree).
defaults:
  - override /synth/video: medium
  - override /synth/foreground: objects
name: synth-bench
seed: 100
splits: {test: 5}
categories: [architecture, sky, open_space, pan, roll]
synth:
  video:
    duration_s: 4.0

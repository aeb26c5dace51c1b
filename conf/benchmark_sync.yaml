# fwstab benchmark sync data=<dataset root> [split=val] | clips=[<clip dir>,...] [preset=medium] [window_s=10] [pairs=300]
#   The sync's offset error against the synthetic clips' true offsets (ms) and its flow pass's cost, per clip and mean:
#   the estimate fwstab stabilize sync=auto makes when nothing is cached.
defaults:
  - hydra: default
  - _self_

hydra:
  job:
    name: benchmark_sync

data: null                # dataset root; the split below
split: val                # val | train | test | all
clips: null               # clip folders instead of a dataset
preset: medium            # DIS preset of the sync's flow: ultrafast | fast | medium (sync=auto's)
width: 320                # px, the working width of the flow (sync=auto's)
window_s: 10              # s from the start of the video; null = all of it (fwstab stabilize sync_window_s)
pairs: 300                # at most ~this many frame pairs, spread evenly; null = every pair (sync_pairs)
out: null                 # the JSON results; null = benchmark_sync.json in the run's folder

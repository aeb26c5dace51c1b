# fwstab benchmark sync data=<dataset root> [split=val] | clips=[<clip dir>,...] [window_s=10] [pairs=300]
#   The sync's error against the synthetic clips' true clocks (ms) and its cost, per clip and mean: the sync
#   fwstab stabilize sync=auto runs when nothing is cached (mode=first_window: the single offset over the first
#   window, DIS preset / width as given).
defaults:
  - hydra: default
  - _self_

hydra:
  job:
    name: benchmark_sync

data: null                # dataset root; the split below
split: val                # val | train | test | all
clips: null               # clip folders instead of a dataset
mode: stabilize           # stabilize: fwstab stabilize's sync (whole flight when the video splits); first_window
preset: medium            # first_window: DIS preset of the sync's flow: ultrafast | fast | medium (sync=auto's)
width: 320                # first_window: px, the working width of the flow (sync=auto's)
window_s: 10              # s of video decoded (stabilize: as windows spread over it; first_window: from the start);
                          # null = all of it (fwstab stabilize sync_window_s)
pairs: 300                # at most ~this many frame pairs, spread evenly; null = every pair (sync_pairs)
out: null                 # the JSON results; null = benchmark_sync.json in the run's folder

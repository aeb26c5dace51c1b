# fwstab benchmark live-gaps data=<dataset root> [split=val] | clips=[<clip dir>,...] [gap_at=1.5] [gap_s=0.3]
#   fwstab live's real camera across a gap of the IMU log against the truth, per way of bridging it (rows): each
#   clip replayed (not paced) with its true offset and the log less gap_s from gap_at, and once whole.
defaults:
  - hydra: default
  - _self_

hydra:
  job:
    name: benchmark_live_gaps

data: null                # dataset root; the split below
split: val                # val | train | test | all
clips: null               # clip folders instead of a dataset
gap_at: 1.5               # s after the first frame (video clock) where the log's gap starts
gap_s: 0.3                # s, the gap's length
after_frames: 6           # frames after the gap its "after" error is the mean over
rows:                     # each: its name, and fwstab live options (imu_bridge, bridge.*) over conf/live.yaml's
  - {name: "rate interpolation (imu_bridge=false)", imu_bridge: false}
  - {name: "flow bridge"}
  - {name: "texture 4 gray levels / px", bridge: {texture: 4.0}}
  - {name: "every sample in the fit (mask_flat=false)", bridge: {mask_flat: false}}
  - {name: "DIS finest_scale 2 (the preset's)", bridge: {finest_scale: 2}}
  - {name: "DIS finest_scale 0", bridge: {finest_scale: 0}}
  - {name: "DIS medium", bridge: {preset: medium}}
  - {name: "samples every 6 px", bridge: {step: 6}}
  - {name: "Lucas-Kanade refinement, 9 px", bridge: {lk: 9}}
out: null                 # the JSON results; null = benchmark_live_gaps.json in the run's folder

# fwstab synthesize out=<folder>   (SPEC 4: synthetic FWStab-like data with ground truth)
defaults:
  - hydra: default
  - synth/camera: walksnail
  - synth/video: small
  - synth/scene: procedural
  - synth/foreground: none
  - synth/flight: fwstab
  - synth/imu: mems500
  - _self_

out: data/synth-small      # dataset root to write (refused if it exists, unless overwrite=true)
name: synth-small
seed: 0                    # every clip's seed derives from this one
overwrite: false
workers: 1                 # clips rendered in parallel (0 = one per CPU core)
splits: {train: 8, val: 2, test: 5}
categories: [architecture, sky, open_space, pan, roll]
imu_orientation: XYZ       # axes of the written imu.csv relative to the camera (Gyroflow string); "yXZ" = paper rig

# fwstab synthesize out=<folder>   (SPEC 4: synthetic FWStab-like data with ground truth)
# The benchmark's test clips with a fault family (conf/synth/faults/), seed for seed, one command per family:
#   fwstab synthesize plan=benchmark synth/faults=<family> out=data/synth-faults-<family> \
#     name=synth-faults-<family>
# then e.g. fwstab benchmark data=data/synth-faults-<family> (clip ids match the clean split's).
defaults:
  - hydra: default
  - synth/camera: walksnail
  - synth/video: small
  - synth/scene: procedural
  - synth/foreground: none
  - synth/flight: fwstab
  - synth/imu: mems500
  - synth/faults: none
  - plan: default            # which clips (name, seed, splits, categories): default | benchmark
  - _self_

out: data/synth-small      # dataset root to write (refused if it exists, unless overwrite=true)
overwrite: false
workers: 1                 # clips rendered in parallel (0 = one per CPU core)
imu_orientation: XYZ       # axes of the written imu.csv relative to the camera (Gyroflow string); "yXZ" = paper rig

# fwstab benchmark floor data=<dataset root> [split=val] | clips=[...] [sync=truth] [checkpoints={...}] [methods=[...]]
#   The sensing floor: the jitter a perfect smoother leaves on the gyro path (the sync's offset), the attenuation
#   ceiling it implies, and the rows' attenuation beside it (rows and options as fwstab benchmark paths; none by default).
defaults:
  - benchmark_paths
  - _self_

hydra:
  job:
    name: benchmark_floor

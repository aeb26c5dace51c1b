# fwstab benchmark bands data=<dataset root> [split=val] | clips=[...] [methods=[...]] [checkpoints={...}] [method=...]
#   The residual rate of each path per frequency band (RMS deg/s; the squares sum to the squared jitter). The rows,
#   clips, sync and planning options are fwstab benchmark paths' (conf/benchmark_paths.yaml).
defaults:
  - benchmark_paths
  - _self_

hydra:
  job:
    name: benchmark_bands

bands: [0.5, 1.25, 2.5, 5.0]   # Hz, the band edges: 0-0.5, 0.5-1.25, 1.25-2.5, 2.5-5, 5 Hz to Nyquist

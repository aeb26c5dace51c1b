# fwstab benchmark oracle data=<dataset root> [split=val] | clips=[<clip dir>,...] [max_zoom=1.1]   (no video rendered)
#   The best ground-truth attenuation any path inside max_zoom reaches (the solver against the true intended path),
#   beside gyroflow_default (its own zoom) and optimal (method.max_zoom=max_zoom), per clip and mean.
defaults:
  - hydra: default
  - pathlevel@_here_: default
  - warp/zoom: adaptive
  - _self_

hydra:
  job:
    name: benchmark_oracle

sync: truth                  # the clips' true IMU offsets (prepared: as fwstab stabilize sync=auto)
max_zoom: 1.1                # the crop budget (>= 1; 1.1 = linear crop 0.91)
iterations: 8                # re-linearisations of the oracle's crop constraints
horizon_lock: 0.0
pitch_lock: 0.0
allow_partial: false
warp:
  rows: 17
  lens_correction: 1.0

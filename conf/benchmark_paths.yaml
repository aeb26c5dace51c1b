# fwstab benchmark paths data=<dataset root> [split=val] | clips=[<clip dir>,...]   (no video rendered)
#   Ground truth of planned paths, per clip and mean: attenuation, jitter, deviation, crop and zoom need, horizon.
#   'methods=[gyroflow_default,plain3d:0.1,lowpass:1.0:2,causal:0.25:3,lowpass-pinned:1]'
#   'checkpoints={full: src/fwstab/weights/full.ckpt}'      each as method=model method.checkpoint=<ckpt>
#   method=optimal method.follow=0.01 warp.zoom.max_zoom=1.1 horizon_lock=1    one method with its options
# Every path is planned as fwstab stabilize plans it (horizon lock, zoom guard, zoom limit's re-plans).
defaults:
  - hydra: default
  - pathlevel@_here_: default
  - method: null             # one conf/method option, scored beside methods / checkpoints (label below)
  - warp/zoom: adaptive
  - _self_

hydra:
  job:
    name: benchmark_paths

methods: null                # path specs: a conf/method name, plain3d:<tau s>, lowpass:<Hz>[:<order>],
                             # causal:<tau s>:<lookahead frames>, gyroflow_default:<smoothness>, optimal:<max_zoom>,
                             # lowpass-pinned:<Hz>[:<order>] (scipy's filtfilt, ends pinned: a diagnostic);
                             # null = [none, gyroflow_default, plain3d, lowpass] unless checkpoints or method= are given
checkpoints: null            # row name -> fwstab train checkpoint (method=model, zoom guard on)
checkpoint_overrides: []     # method.* overrides of the checkpoints' rows, e.g. ["method.zoom_guard=false"]
label: null                  # the method= row's name; null = its conf/method option
horizon_lock: 0.0            # as fwstab stabilize: 0..1 of the roll against gravity removed
pitch_lock: 0.0
horizon_post: false          # the lock as the post-step also for a method that levels itself (optimal)
allow_partial: false         # an IMU that does not cover the video: score only the covered frames
warp:
  rows: 17                   # real-camera rows per frame (rolling shutter)
  lens_correction: 1.0       # as fwstab stabilize (the output's projection: optimal's budget, the zoom)

# fwstab sync clip=<clip folder>   (SPEC 5.2: IMU time offset and orientation from optical flow)
defaults:
  - hydra: tool
  - motion/flow: dis
  - _self_

clip: ???               # a clip folder (meta.yaml, video, imu.csv)
working_width: 320
rotation_step: 4
search_s: [-0.5, 0.5]
coarse_step_s: 0.002
orientations: false     # score the 24 proper orientation strings (for a log whose axes are unknown)
readout: false          # also fit the rolling-shutter readout time (s) with the offset, from per-band flow
plot: null              # PNG path of the sync plot; null = none
write_meta: false       # store the offset or clock (and orientation) in the clip's meta.yaml (atomically)
clock: true             # the offset over the whole flight: drift and steps (a ClockModel); false: one offset
sync_window_s: null     # clock=true: decode at most this many seconds of frames, spread over the video; null = all
sync_pairs: null        # ... measuring at most ~this many frame pairs; null = every pair

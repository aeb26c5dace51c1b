# Parameters of the motion preparation (fwstab.motion.prepare.PrepareConfig); used by prepare and train.
working_width: 320    # optical flow is computed at this width (height by aspect)
store_size: [64, 112] # (H, W) of the cached flow fields and masks (the network's input size)
frames_size: [64, 112]  # (H, W) of the cached RGB frames for the photometric losses
rotation_step: 4
predicted_step: 8     # px grid of the gyro-predicted flow (upsampled bilinearly: the field is smooth)
skip_loop_filter: true  # decode without deblocking (~17 % less decoding; sub-pixel at the working width)
sync_dis_preset: medium # the sync pairs' rotations from DIS at this preset (null: the configured flow's); the
                        # sync needs medium's precision (fast: 0.26 ms mean error, ~1 dB lost; docs/research/sync-and-flow-preset.md)
sync:
  enabled: true
  search_s: [-0.5, 0.5]   # offsets searched (t_video = t_imu + offset)
  coarse_step_s: 0.002
  orientations: false     # also score the 24 proper IMU orientation strings
  min_confidence: 0.3

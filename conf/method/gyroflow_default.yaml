# Gyroflow's default smoothing (SPEC 9), re-implemented from its published algorithm: two passes of forward +
# backward slerp exponential smoothing whose time constant moves from max_smoothness (slow motion) to
# alpha_0_1s (at max velocity = 500 deg/s * smoothness, halved with the second pass) by angular speed.
# See fwstab/smoothing/gyroflow_default.py for the steps. Defaults are Gyroflow's.
_target_: fwstab.smoothing.gyroflow_default.GyroflowDefault
smoothness: 0.5           # main slider (0.001..1): higher = smoother (a higher speed counts as "fast")
max_smoothness: 1.0       # s, time constant for slow motion
alpha_0_1s: 0.1           # s, time constant at the max velocity (extrapolated above it)
second_pass: true         # distance-weighted second pass
per_axis: false           # separate speeds / weights per camera axis (x pitch, y yaw, z roll)
smoothness_pitch: 0.5     # per_axis only
smoothness_yaw: 0.5
smoothness_roll: 0.5
max_velocity_deg_s: 500.0 # Gyroflow's constant

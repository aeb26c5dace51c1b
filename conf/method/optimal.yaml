# Crop-budgeted path (Grundmann et al. 2011, L1-optimal camera paths, on rotations): the smoothest virtual camera
# (weighted per-frame angular velocity, acceleration, jerk) whose output frame at max_zoom stays inside the source
# for every row of every frame (rolling shutter, lens), re-linearised `iterations` times, over overlapping windows.
# Frames the budget cannot hold follow the real camera closer and are named in a warning. See
# fwstab/methods/optimal.py and fwstab/smoothing/optimal_path.py. Weights chosen on data/synth-v5 val-000..004.
_target_: fwstab.methods.optimal.OptimalMethod
max_zoom: 1.1             # the crop budget (>= 1; 1.1 = linear crop 0.91)
velocity: 0.0             # weight of |omega|^2 (rad/frame), l1: |omega|
acceleration: 10.0        # weight of the per-frame change of omega
jerk: 1.0e5               # weight of its next difference (1e4 before session 8; val5 24.69 -> 25.43 dB with 6 iterations)
follow: 0.01              # weight of |log(target^-1 virtual)|^2 (rad): a pull to follow_path (0 = Grundmann's pure form)
follow_path: gyroflow_default  # the target of `follow`: gyroflow_default (its smoothed path) or real (the real camera)
lock_weight: 1.0          # with horizon_lock / pitch_lock: weight of the levelled target on the roll / pitch axis
relative: false           # true: the velocity / acceleration / jerk terms are of the deviation from follow_path, not of the camera
norm: l2                  # l2 (a QP) or l1 (an LP, Grundmann's: piecewise constant / linear / parabolic paths)
window_s: 4.0             # s per solved window (memory stays flat on long clips)
overlap_s: 1.0            # s each window solves beyond what it keeps (the next window redoes them)
iterations: 6             # re-linearisations of the constraints about the last solution (3 before session 8)
samples_per_side: 12      # output border points per side in the constraints (corners included)
margin_px: null           # px the border points keep from the source border; null = 0.5 px per 640 px of width
slack_weight: 1.0e8       # penalty per rad of border violation, times the largest weight (the exact-penalty slack)

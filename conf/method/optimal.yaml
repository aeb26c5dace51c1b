# Crop-budgeted path (Grundmann et al. 2011, L1-optimal camera paths, on rotations): the smoothest virtual camera
# (weighted per-frame angular velocity, acceleration, jerk) whose output frame at max_zoom stays inside the source
# for every row of every frame (rolling shutter, lens), re-linearised `iterations` times, over overlapping windows.
# Frames the budget cannot hold follow the real camera closer and are named in a warning. See
# fwstab/methods/optimal.py and fwstab/smoothing/optimal_path.py. The defaults (chosen on validation flights,
# docs/research/optimal-path.md): relative, velocity only, to the lowpass path = the least frame-to-frame change of
# the deviation from the low-pass path (the SPEC's jitter metric with lowpass for the intended path). The
# Grundmann-style costs on the camera: relative=false velocity=0 acceleration=10 jerk=1e5 follow=0.01
# follow_path=gyroflow_default.
_target_: fwstab.methods.optimal.Optimal
max_zoom: 1.1             # the crop budget (>= 1; 1.1 = linear crop 0.91)
velocity: 1.0             # weight of |omega|^2 (rad/frame; relative: of the deviation from follow_path), l1: |omega|
acceleration: 0.0         # weight of the per-frame change of omega (0.1: v20 25.86, 1: 25.77 dB; footage-val 11.35, 11.17)
jerk: 0.0                 # weight of its next difference
follow: 0.0               # weight of |log(target^-1 virtual)|^2 (rad): a pull to follow_path (0.001: v20 25.34, 0.01: 24.13 dB)
follow_path: lowpass      # the target: lowpass (conf/method/lowpass.yaml's defaults), gyroflow_default, or real
lock_weight: 1.0          # with horizon_lock / pitch_lock: weight of the levelled target on the roll / pitch axis
relative: true            # the velocity / acceleration / jerk terms are of the deviation from follow_path (false: of the camera)
norm: l2                  # l2 (a QP) or l1 (an LP, Grundmann's: piecewise constant / linear / parabolic paths)
window_s: 4.0             # s per solved window (memory stays flat on long clips)
overlap_s: 1.0            # s each window solves beyond what it keeps (the next window redoes them)
iterations: 6             # re-linearisations of the constraints about the last solution
samples_per_side: 12      # output border points per side in the constraints (corners included)
margin_px: null           # px the border points keep from the source border; null = 0.5 px per 640 px of width
slack_weight: 1.0e8       # penalty per rad of border violation, times the largest weight (the exact-penalty slack)

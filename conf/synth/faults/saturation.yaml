# Gyro saturation: every axis clips at ±full scale as a sensor does (the reading sticks at the full scale).
family: saturation
saturation:
  full_scale_dps: null           # deg/s, one value or [x, y, z]; null = set per clip from clipped_fraction
  clipped_fraction: [0.03, 0.10] # drawn per clip: fraction of the samples inside the video with an axis clipped

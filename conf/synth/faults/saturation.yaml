# Gyro saturation: every axis clips at ±full scale as a sensor does (the reading sticks at the full scale).
# Measured on the benchmark's 5 test clips (plan=benchmark): full scale 134-400 deg/s, 5.1-9.9 % of the samples
# inside the video clipped (mean 7.0 %; 4.0-9.1 % of the whole log), mostly x (pitch, the wing beat), also z on
# pan and roll. A fixed full_scale_dps: 250 would clip 8.7 % of that split, all of it on the sky clip (43 %).
family: saturation
saturation:
  full_scale_dps: null           # deg/s, one value or [x, y, z]; null = set per clip from clipped_fraction
  clipped_fraction: [0.03, 0.10] # drawn per clip: fraction of the samples inside the video with an axis clipped

# A bad real flight: every IMU fault at once, with motion blur and heavy-ish compression. Measured on the
# benchmark's 5 test clips: 2.4-5.0 % of the video's samples clipped, 2 dropouts of 70-146 ms, drift and steps as
# in clock.yaml, one vibration burst, blur 8 ms (1-32 sub-exposures), 12-15 % of the clean file size (27-31 dB).
family: mixed
saturation:
  clipped_fraction: [0.02, 0.05]
dropouts:
  count: 2
  length_ms: [60.0, 160.0]
clock:
  drift_ppm: [500.0, 2000.0]
  steps: 1
  step_ms: [25.0, 300.0]
bias_walk:
  rate: 0.002
vibration:
  count: 1
  amplitude: [0.5, 1.5]
  duration_s: [0.2, 0.5]
misalignment:
  scale_error: 0.02
  angle_deg: 3.0
jitter:
  sigma_ms: 0.3
blur:
  exposure_s: 0.008
compression:
  crf: 32

# A bad real flight: every IMU fault at once, with motion blur and heavy-ish compression.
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

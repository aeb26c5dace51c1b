# Bursts of high-frequency gyro noise (motor / wing-drive vibration through a loose mount).
family: vibration
vibration:
  count: 2                 # bursts per clip, inside the video
  amplitude: [0.5, 2.0]    # rad/s RMS per axis within a burst
  duration_s: [0.2, 0.6]
  freq_hz: [60.0, 240.0]   # carrier (aliased by the IMU's rate, as a real one is)

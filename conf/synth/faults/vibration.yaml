# Bursts of high-frequency gyro noise (motor / wing-drive vibration through a loose mount). Measured on the
# benchmark's 5 test clips (plan=benchmark): 2 bursts each, 0.22-0.60 s, 0.57-1.91 rad/s RMS, carriers 73-240 Hz.
family: vibration
vibration:
  count: 2                 # bursts per clip, inside the video
  amplitude: [0.5, 2.0]    # rad/s RMS per axis within a burst
  duration_s: [0.2, 0.6]
  freq_hz: [60.0, 240.0]   # carrier (aliased by the IMU's rate, as a real one is)

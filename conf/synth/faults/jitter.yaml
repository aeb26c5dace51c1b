# Noise on the logged timestamps (the samples themselves stay regular on the IMU clock), as phone and USB loggers
# stamp. Measured on the benchmark's 5 test clips: 0.293-0.303 ms RMS at 500 Hz (15 % of the period).
family: jitter
jitter:
  sigma_ms: 0.3            # per timestamp, 1 sigma (clipped to ±0.4 sample periods)

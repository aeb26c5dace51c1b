# Noise on the logged timestamps (the samples themselves stay regular on the IMU clock).
family: jitter
jitter:
  sigma_ms: 0.3            # per timestamp, 1 sigma (clipped to ±0.4 sample periods)

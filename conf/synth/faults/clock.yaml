# The IMU clock drifts and steps: t_video = (1 + drift) t_imu + offset (+ size after each step). Flight
# controllers drift 20-30 ms per minute (330-500 ppm); joined loop-recorded logs step by ~300 ms.
family: clock
clock:
  drift_ppm: [500.0, 2000.0]  # magnitude drawn per clip, random sign
  steps: 1                    # offset steps inside the video
  step_ms: [25.0, 300.0]      # magnitude drawn per step, random sign

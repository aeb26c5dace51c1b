# The IMU clock drifts and steps: t_video = (1 + drift) t_imu + offset (+ size after each step). Flight
# controllers drift 20-30 ms per minute (330-500 ppm); joined loop-recorded logs step by ~300 ms.
# Measured on the benchmark's 5 test clips (plan=benchmark, 4 s): drift -1008, -753, +973, +1341, +1711 ppm,
# steps -266, -207, -50, -27, +70 ms; the offset moves by 27-270 ms within a clip.
family: clock
clock:
  drift_ppm: [500.0, 2000.0]  # magnitude drawn per clip, random sign
  steps: 1                    # offset steps inside the video (size > 0: motion unmeasured; < 0: measured twice)
  step_ms: [25.0, 300.0]      # magnitude drawn per step, random sign

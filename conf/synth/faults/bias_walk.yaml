# Bias instability: a random walk on the gyro bias. 0.002 rad/s/√s is 0.9 deg/s after a minute, what a board
# warming by ~20 K does to a consumer MEMS gyro (~0.015 deg/s/K) and then some. Measured on the benchmark's 5 test
# clips (plan=benchmark, 5.3 s logs): largest |walk| 3.0-10.6 mrad/s per axis (the constant bias: 10 mrad/s 1σ).
family: bias_walk
bias_walk:
  rate: 0.002              # rad/s/√s

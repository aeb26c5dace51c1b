# Bias instability: a random walk on the gyro bias.
family: bias_walk
bias_walk:
  rate: 0.002              # rad/s/√s

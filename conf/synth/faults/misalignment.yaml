# Per-axis scale error and a small rotation of the IMU frame: gyro = diag(1 + s) R ω + ...
family: misalignment
misalignment:
  scale_error: 0.02        # 1 sigma per axis
  angle_deg: 3.0           # rotation about a random axis

# Per-axis scale error and a small rotation of the IMU frame: gyro = diag(1 + s) R ω + ... (cross-axis
# sensitivity and a board mounted a few degrees off). Measured on the benchmark's 5 test clips: scales
# 0.968-1.019, a 3 degree rotation each.
family: misalignment
misalignment:
  scale_error: 0.02        # 1 sigma per axis
  angle_deg: 3.0           # rotation about a random axis

# Anything telemetry-parser reads (GoPro GPMF, Sony, Insta360, DJI, Betaflight blackbox, ...): the IMU is read
# from video=<file> itself unless imu=<log> names another file.
_target_: fwstab.data.importers.load_telemetry
_partial_: true

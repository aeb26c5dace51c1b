# A plain table t,gx,gy,gz[,ax,ay,az] (imu=<file>; header row optional) in the units below.
_target_: fwstab.data.importers.load_csv
_partial_: true
_convert_: all
gyro_unit: rad/s        # rad/s | deg/s
accel_unit: m/s^2       # m/s^2 | g
time_unit: s            # s | ms | us | ns
columns: null           # order of a headerless table, e.g. [t, gx, gy, gz]; null = t,gx,gy,gz,ax,ay,az
frames: null            # optional frame-times table frame,t_start (time_unit, the IMU's clock), e.g. frames.csv

# The paper's raw IMU log (imu=<file>): a .gcsv, or a table of counts (see fwstab.io.fwstab_log).
_target_: fwstab.data.importers.load_fwstab_log
_partial_: true
_convert_: all
columns: [t, gx, gy, gz, ax, ay, az]  # order of a headerless table ("-" skips a column)
tscale: 0.001           # s per time unit
gscale: 0.00053263221   # rad/s per gyro count
ascale: 0.0001220703125 # g per accelerometer count (1/8192; the paper prints 0.00012207031)

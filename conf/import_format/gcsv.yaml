# Gyroflow .gcsv (imu=<file.gcsv>): orientation, readout and scales come from its header.
_target_: fwstab.data.importers.load_gcsv
_partial_: true

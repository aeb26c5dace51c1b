# Plain 3D (SPEC 9): forward + backward slerp exponential smoothing with one time constant.
_target_: fwstab.smoothing.plain3d.Plain3D
time_constant: 0.25       # s (Gyroflow's default); <= 0 disables smoothing

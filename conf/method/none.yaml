# No stabilization: virtual = real (the warp still removes lens distortion and rolling-shutter skew).
_target_: fwstab.smoothing.none.None_

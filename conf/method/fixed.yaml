# Fixed camera: hold one orientation for the whole clip (black borders / large zoom when the platform moves).
_target_: fwstab.smoothing.fixed.Fixed
reference: null           # [w, x, y, z] camera-to-world quaternion to hold; null = the orientation of `frame`
frame: 0                  # frame whose real orientation is held (negative counts from the end)

# ffmpeg's vid.stab (SPEC 9): 2D feature-path smoothing without IMU, vidstabdetect + vidstabtransform. Needs an
# ffmpeg built with libvidstab (Debian's: apt-get install ffmpeg). Uses its own warp and zoom, not ours.
_target_: fwstab.methods.vidstab.VidStab
shakiness: 5              # 1..10, how shaky the input is
accuracy: 15              # 1..15, detection accuracy
stepsize: 6               # px, search step
mincontrast: 0.25         # 0..1, below it a measurement field is discarded
smoothing: 10             # frames each side of the smoothing window (camera path low-pass)
optzoom: 1                # 0 = none, 1 = static zoom hiding the borders, 2 = adaptive zoom
zoom: 0.0                 # % extra zoom
interpol: bicubic         # no | linear | bilinear | bicubic
crop: black               # keep | black
ffmpeg: ffmpeg            # the ffmpeg executable

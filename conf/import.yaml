# fwstab import import_format=<gcsv|telemetry|deepfvs|fwstab_log|csv> imu=... video=... lens=... out=...
# e.g.  fwstab import import_format=gcsv imu=flight.gcsv video=flight.mp4 lens=walksnail.json \
#           out=data/flights/clips/flight-001
#       fwstab import import_format=telemetry video=../shared/data/real/gopro-karma/karma.mp4 \
#           'lens={model: fisheye, fx: 300, fy: 300, cx: 426.5, cy: 239.5, dist: [0, 0, 0, 0]}' out=clips/karma
defaults:
  - hydra: tool
  - import_format: gcsv
  - _self_

imu: null               # the IMU log (.gcsv, raw FWStab log, plain csv) or the DeepFVS clip folder; telemetry: the video
video: null             # the video (copied or hard-linked into the clip; never modified)
out: ???                # the clip folder to write (refused if it exists, unless overwrite=true)
lens: null              # Gyroflow lens-profile .json, or {model, fx, fy, cx, cy, dist[, width, height, readout]}
orientation: null       # IMU-to-camera axes (SPEC 2, e.g. yXZ); null = the log's own, else XYZ
readout: null           # rolling-shutter frame readout in s; null = from the log, else the lens profile, else 0
time_offset: 0.0        # t_video = t_imu + time_offset (the sync step refines it)
category: unknown       # architecture | sky | open_space | pan | roll | ...
licence: ""
overwrite: false
coverage_tolerance: null  # s the IMU may miss at each end of the video; null = two IMU sample periods
orientation_search:       # an orientation nobody gave (not the log, the camera, orientation=): chosen by the
  _target_: fwstab.motion.orientation.OrientationSearch   # sync search over the first window_s of video
  window_s: 10.0          # (refused when no orientation is clearly best); null = record XYZ and warn
  working_width: 320

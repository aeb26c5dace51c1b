# Rows missing from imu.csv (a logger that stalls), placed inside the video.
family: dropouts
dropouts:
  count: 4                 # per clip
  length_ms: [60.0, 160.0]
  min_gap_ms: 100.0

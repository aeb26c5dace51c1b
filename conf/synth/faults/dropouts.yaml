# Rows missing from imu.csv (a logger that stalls), placed inside the video. Measured on the benchmark's 5 test
# clips (plan=benchmark, 4 s): 4 dropouts each of 62-156 ms, 6.3-9.7 % of the rows missing.
family: dropouts
dropouts:
  count: 4                 # per clip
  length_ms: [60.0, 160.0]
  min_gap_ms: 100.0

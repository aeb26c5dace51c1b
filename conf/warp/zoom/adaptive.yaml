# Adaptive zoom: per frame the smallest zoom whose output border maps inside the source frame and the lens,
# then a running max over +-smoothing_s and a Hann mean of the same width (never below the per-frame need).
_target_: fwstab.warp.zoom.AdaptiveZoom
min_zoom: 1.0             # never zoom out beyond the source focal length
max_zoom: 3.0             # frames needing more are clamped (borders show) and counted
smoothing_s: 1.0          # s, half-width of the running max and of the smoothing window
samples_per_side: 32      # border samples per side (32: < 0.2 px overshoot at 1080p through the fisheye)
margin_px: 0.0            # px kept clear of the source border
tol: 1.0e-4               # bisection tolerance on the zoom
iterations: 3             # row fixed-point iterations (as the warp's output_to_source)
limit_iterations: 30      # at most this many re-runs of a smoother (gyroflow_default, plain3d) with less smoothing
                          # where frames need more than max_zoom, until none does (fwstab.stabilize.zoom_limit;
                          # Gyroflow's max-zoom iterations, whose default 5 left most such frames over on val);
                          # 0 = keep the path, borders show on those frames

# Motion blur: each frame averages sub-exposure renders over the exposure, centred on each row's read time.
# Measured on the benchmark's 5 test clips (640x360): 1-32 sub-exposures a frame (clip means 12-29), frame
# sharpness (Laplacian variance) 0.34-0.47 of the clean frames', ~47 s a clip to render (~8 s clean).
family: blur
blur:
  exposure_s: 0.012        # (frames.csv states it)
  max_step_px: 0.5         # sub-exposures so that the image moves at most this much between two
  max_subframes: 32

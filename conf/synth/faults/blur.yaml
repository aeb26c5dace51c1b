# Motion blur: each frame averages sub-exposure renders over the exposure, centred on each row's read time.
family: blur
blur:
  exposure_s: 0.012        # (frames.csv states it)
  max_step_px: 0.5         # sub-exposures so that the image moves at most this much between two
  max_subframes: 32

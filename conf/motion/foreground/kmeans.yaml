# Foreground-motion removal (SPEC 5.4, the paper): 2-means on each flow field's vectors (on the residual
# against the gyro-predicted rotational flow when given, else against a robust cubic model of the flow),
# keep the background cluster (the one agreeing with the prediction, else the larger), clean the mask,
# fill the removed vectors from the mean of valid 3x3 neighbours until filled.
# Called as fg(flow, predicted=None, image=None) -> ForegroundResult(mask, flow_clean, background_label, stats).
# Pixel values are at the working resolution. See fwstab.motion.foreground for the method.
_target_: fwstab.motion.foreground.KMeansForeground
min_separation: 0.5           # px: centroids closer than this = no moving object (empty mask)
min_contrast: 2.5             # separation / pooled spread along it below this = one cluster (empty mask)
max_splits: 1                 # > 1: split the kept cluster again (several independently moving objects)
poly_degree: 3                # robust polynomial model of the flow without a prediction (null: off)
poly_degree_predicted: 1      # robust model of flow - predicted (absorbs small sync / bias errors; null: off)
max_samples: 1024             # vectors (regular subsample) used for the fit and the 2-means
min_background_fraction: 0.25 # the prediction-agreeing cluster must hold this much, else keep the larger
min_texture: 1.0e-4           # textureless (flat sky) below this structure-tensor eigenvalue: no evidence
open_size: 3                  # px opening kernel (drops isolated outliers; 0 = off)
close_size: 5                 # px closing kernel (fills pinholes; 0 = off)
min_area: 0.002               # fraction of the frame: smaller components are dropped
occlusion: true               # remove the occluded-background band from the mask (still filled)
grow: -1                      # px: erode (< 0) or dilate (> 0) the final mask (-1: DIS patch overshoot)
fill_margin: 2                # px: the filled region is the moving region grown by this
edge_margin: 1.0              # px: pixels carried out of the next frame are no object
max_fill_iterations: null     # null: fill until every masked vector is replaced

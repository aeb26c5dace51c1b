# fwstab evaluate input=<original video | clip dir> output=<stabilized video> [path=<npz>] [json=<file>]
#   (SPEC 7: stability, distortion, cropping from SIFT homographies; ground-truth metrics on synthetic clips)
defaults:
  - hydra: tool
  - _self_

hydra:
  job:
    name: evaluate

input: ???                # the original: a video file, or a clip folder (synthetic: ground truth from gt/)
output: ???               # the stabilized video (any size; compared at features.eval_width)
gt: null                  # a synthetic clip folder for the ground-truth metrics; null = the input's, if any
path: null                # virtual path .npz (t, q_virtual[, q_real, rows, q_rows, frames]);
                          # null = <output stem>.path.npz when it exists, else ground-truth metrics are skipped
json: null                # metrics JSON; null = <output stem>.metrics.json beside the output; false = none
features:
  eval_width: 320         # px: both videos resized to this width (aspect kept) before SIFT (speed: see
                          # fwstab.metrics.evaluate; 640 gives the same scores within ~0.02, ~6x slower)
  ratio: 0.7              # Lowe ratio test
  min_matches: 10         # fewer good matches = a failed pair (counted, never silently replaced)
  ransac_px: 5.0          # RANSAC threshold, px at the evaluation resolution
  max_features: 0         # 0 = every SIFT keypoint (as the public scripts); N = the N strongest
  cache: true             # reuse the input's features (cache keyed by path, size, mtime, eval_width)
  cache_dir: null         # null = $XDG_CACHE_HOME/fwstab/features (~/.cache/fwstab/features)
  workers: 2              # threads computing features, and threads matching pairs
  opencv_threads: null    # cv2.setNumThreads; null = OpenCV's default

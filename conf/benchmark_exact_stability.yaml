# fwstab benchmark exact-stability work_dir=<fwstab benchmark work dir> data=<dataset root> ['methods=[...]'] [sift=true]
#   The paper's stability from the exact homographies of the rendered paths (ground truth) beside the SIFT one, and
#   the SIFT homographies' per-pair error against the exact ones.
defaults:
  - hydra: default
  - _self_

hydra:
  job:
    name: benchmark_exact_stability

work_dir: ???                # a fwstab benchmark work folder (videos/<clip>/<method>.mp4 + .path.npz)
data: null                   # the dataset root of its clips (ground truth)
methods: [gyroflow_default, plain3d, model-full, none, intended]   # video stems; intended = a perfect stabilizer
sift: true                   # also the SIFT homographies of the videos (false: the exact series only)
features:                    # the SIFT settings (as conf/benchmark.yaml's)
  eval_width: 320
  ratio: 0.7
  min_matches: 10
  ransac_px: 5.0
  max_features: 0
  cache: true
  cache_dir: null
  workers: 2
  opencv_threads: null
out: null                    # the JSON results; null = benchmark_exact_stability.json in the run's folder

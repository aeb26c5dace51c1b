# fwstab benchmark live [sizes=[[1280,720]]] [synth.video.duration_s=8] [quality=true]
# The live mode's latency per frame (arrival to output) on synthetic clips replayed at their real pace, and
# (quality=true) its paths beside the offline ones at path level (fwstab.benchmark.live).
defaults:
  - hydra: default
  - synth/camera: walksnail
  - synth/video: hd          # 60 fps; the size from sizes
  - synth/scene: procedural
  - synth/foreground: none
  - synth/flight: fwstab
  - synth/imu: mems500
  - _self_

hydra:
  job:
    name: benchmark_live

synth:
  video:
    duration_s: 8.0
cache_dir: data/bench        # where the clips are rendered (once) and the outputs written (deleted after)
category: architecture
seed: 1
sizes: [[1280, 720], [1920, 1080]]
latency: true
lookahead: 3                 # method=causal's look-ahead (frames)
time_constant: 0.25          # s
path: adaptive               # the live path: adaptive | plain
zoom: 1.15
preset: ultrafast            # x264 preset (tune=zerolatency)
crf: 20
model_rows: true             # also method=model's rows (fwstab live method=model: the online network frame by frame)
model_checkpoint: null       # null: the shipped online weights (src/fwstab/weights/online.ckpt)
model_lookaheads: [3, 5]     # its L: the first also for the latency rows (3: the least; 5: every input final)
quality: false               # also the path-level quality table
quality_clips: 5             # synthetic clips, over the categories (seeds quality_seed..; the live path's defaults
quality_seed: 1005           # were chosen on seeds 1000..1004)
categories: [architecture, sky, open_space, pan, roll]
quality_video: {width: 320, height: 180, duration_s: 4.0}
quality_data: null           # a dataset root: its quality_split clips instead of the generated ones (e.g. the
                             # synthetic test split fwstab benchmark renders, data/synth-bench)
quality_split: test
quality_zooms: [1.15, 1.25]  # the live rows' fixed zooms
paths: [plain, adaptive]
crops: [keeper, clamp]       # the adaptive rows' crop (keeper: fwstab.live.crop; clamp: the per-frame pull)
keeper: {}                   # the keeper's knobs for those rows, e.g. +keeper.release_s=0 (conf/live.yaml's keys)
lookaheads: [0, 3, 6]
report_dir: null             # also write the report here (README.md, results.json); make report-live: reports/live
regenerate: null             # the command the report names to rebuild it (null: the one that ran)

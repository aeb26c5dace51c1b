# fwstab benchmark throughput [clip=<clip folder>] [synth.video.duration_s=5] [repeats=3]
# Stabilize (gyroflow_default) fps vs a plain PyAV decode + encode of the same 1080p60 clip, same encoder settings,
# measured in the same run, and each job's peak memory.
defaults:
  - hydra: default
  - synth/camera: walksnail
  - synth/video: hd          # 1920x1080, 60 fps, 20 s
  - synth/scene: procedural
  - synth/foreground: none
  - synth/flight: fwstab
  - synth/imu: mems500
  - _self_

hydra:
  job:
    name: benchmark_throughput

clip: null                   # a clip folder; null = render a synthetic one (synth.*) into cache_dir, once
cache_dir: data/bench        # where the synthetic clip is cached
work_dir: data/bench/out     # the jobs' outputs (deleted after each job)
category: architecture       # synthetic clip's flight category
seed: 1
stabilize_method: gyroflow_default  # conf/method/ option for the stabilize job
stabilize_zoom: adaptive     # conf/warp/zoom/ option
preset: ultrafast            # x264 preset, both jobs
crf: 20                      # x264 CRF, both jobs
repeats: 1                   # alternate baseline / stabilize this many times; medians reported
isolate: true                # each job in its own subprocess (its own peak RSS)
kernels: [auto]              # one stabilize job per warp.kernel (auto | native | opencv), e.g. [native, opencv]
stabilize_overrides: []      # extra overrides for the stabilize jobs (loop and process), e.g. [warp.fixed_point=true]
process: false               # first time whole processes: fwstab stabilize vs the ffmpeg CLI
process_jobs: null           # which (ffmpeg always): [offset_known, sync_auto, model]; null = all
loop: true                   # also the decode -> warp -> encode loop table (below the process table)
job: null                    # internal: run one job (baseline | stabilize) and print its result
kernel: auto                 # internal: the stabilize job's warp.kernel

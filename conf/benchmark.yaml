# fwstab benchmark [data=<dataset root> | clips=[<clip dir>,...]] [workers=2]
#   Every method (conf/method/) and the trained model with its ablations over the test clips ->
#   <report_dir>/README.md (the paper's Table 2 shape + ground truth + fps, per category), figures, TensorBoard.
# Parallel clips over a Hydra launcher, then one plain run (everything cached) writes the report:
#   fwstab benchmark -m hydra/launcher=joblib num_shards=2 shard=0,1 && fwstab benchmark
# Your own model: +checkpoints.full=outputs/train/<run>/checkpoints/last.ckpt (else full = the shipped weights);
# fewer: models=[full] methods=[none]
defaults:
  - hydra: default
  - synth/camera: walksnail
  - synth/video: medium        # 640x360, 60 fps (duration below)
  - synth/scene: procedural
  - synth/foreground: objects
  - synth/flight: fwstab
  - synth/imu: mems500
  - motion/flow: dis_fast
  - motion/foreground: kmeans
  - motion/prepare: default
  - _self_

hydra:
  job:
    name: benchmark

data: null                     # dataset root; null = the embedded default (default_data)
split: test                    # the dataset split benchmarked (all = every clip)
clips: null                    # clip folders instead of a dataset, e.g. [data/real/clips/gopro]
prepare: true                  # prepare the dataset's clips first (flow, foreground, IMU sync; cached)
default_data:                  # the synthetic FWStab-like test split: one clip per category
                               # (conf/plan/benchmark.yaml repeats it for fwstab.synthesize: a faulted copy is
                               #  fwstab synthesize plan=benchmark synth/faults=<family>
                               #  out=data/synth-faults-<family> name=synth-faults-<family>, then data=<that>)
  out: data/synth-bench
  name: synth-bench
  seed: 100
  splits: {test: 5}
  categories: [architecture, sky, open_space, pan, roll]
  imu_orientation: XYZ
  workers: 1
synth:
  video:
    duration_s: 4.0

methods: [none, fixed, plain3d, lowpass, gyroflow_default, causal, flow_only, optimal, vidstab]   # conf/method/ options
models: [full, online, fc_head, concat_fusion, no_fg_removal, single_stage]  # full = the training defaults (the
                               # offline model); the rest are conf/variant/ (online, paper) or conf/ablation/ names
checkpoints: {}                # model name -> checkpoint; a model without one is trained (train_models) into
                               # <work_dir>/models/<name>, or reused from there
use_shipped: true              # model full without a checkpoint = the shipped weights (src/fwstab/weights)
train_models: true
# fwstab.train overrides for the models trained here: the shipped weights' recipe (make train-full)
train_overrides: [default_data.out=data/synth-train32, default_data.name=synth-train32,
  "default_data.splits={train: 32, val: 2, test: 0}", steps_scale=0.3, final_eval=false, test_after_fit=false]
stabilize_overrides: []        # for every run, e.g. [warp/zoom=fixed]
features:                      # metric features (as conf/evaluate.yaml)
  eval_width: 320
  ratio: 0.7
  min_matches: 10
  ransac_px: 5.0
  max_features: 0
  cache: true
  cache_dir: null
  workers: 2
  opencv_threads: null
workers: 1                     # clips in parallel processes (0 = one per CPU core)
shard: 0                       # this job runs clips with index % num_shards == shard
num_shards: 1
rerun: false                   # redo runs whose stored result is still valid
work_dir: outputs/benchmark    # videos, per-run results, trained models, TensorBoard (tb/)
report_dir: reports/benchmark  # README.md, results.json, table.csv, figures
regenerate: make report     # the command the report names for rebuilding it (make report-real, make report-footage)
tensorboard: true
figures:
  clip: null                   # clip id for the trajectory / stage / IMU / frame figures; null = by category
  category: roll
  frames: [40, 120, 200]       # frame indices shown side by side
  frame_methods: [gyroflow_default, flow_only, vidstab, "model:full"]
  width: 320

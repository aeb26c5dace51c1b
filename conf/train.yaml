# fwstab train [data=<dataset root>] [+ablation=fc_head|concat_fusion|no_fg_removal|single_stage]
# Sweep: fwstab train -m +ablation=fc_head,concat_fusion,no_fg_removal,single_stage
# With data=null it synthesizes (default_data) and prepares the embedded default dataset first.
defaults:
  - hydra: default
  - model/flow_encoder: cnn
  - model/imu_encoder: lstm
  - model/fusion: cross_attention
  - model/head: lstm
  - training/stages: paper
  - trainer: cpu
  - motion/flow: dis_fast
  - motion/foreground: kmeans
  - motion/prepare: default
  - synth/camera: walksnail
  - synth/video: train
  - synth/scene: procedural
  - synth/foreground: objects
  - synth/flight: fwstab
  - synth/imu: mems500
  - _self_

data: null                  # dataset root; null = the embedded default (default_data)
extra_data: []              # more training clips: each a dataset root, or a mapping like default_data plus
                            # faults: <conf/synth/faults option> [faults_off: [<part>, ...], e.g. mixed's clock]
                            # (synthesized once with this run's synth settings and those faults); their train
                            # clips join the training split
default_data:
  out: data/synth-train
  name: synth-train
  seed: 0
  splits: {train: 8, val: 2, test: 2}
  categories: [architecture, sky, open_space, pan, roll]
  imu_orientation: XYZ
  workers: 1
tensorboard:
  root: logs/tensorboard    # every run (single or a sweep's) logs under this root: tensorboard --logdir logs/tensorboard
  name: null                # the run's folder; null = its overrides (ablation=fc_head; default for none)
hydra:
  callbacks:
    sweep_summary:          # a -m sweep ends with a table of each run's validation figures (<sweep dir>/summary.md)
      _target_: fwstab.apps.train_runs.SweepSummary
ablation: full              # a name for the run (set by +ablation=...), shown in TensorBoard's hparams
seed: 0
steps_scale: 0.3            # every stage's iterations x this: 0.3 = 60 + 90 + 150 iterations, the paper's 3-stage shape;
                            # 1.0 = the paper's 1000 (it scored lower on validation: docs/research/training-schedule.md)
ckpt_path: null             # resume from this checkpoint (e.g. <run>/checkpoints/last.ckpt)
checkpoints:
  keep: 3                   # per-epoch checkpoints kept (the newest; null = all, 0 = none); last.ckpt is always
                            # current (rewritten atomically at every epoch start and at the end)
model:
  dim: 128
  prior: lowpass            # none | plain3d | gyroflow | causal | lowpass: predict a residual on this classical path
                            # (computed on the whole clip; causal: the online fixed-lag smoother, window.prior_*;
                            # none = the paper: the correction applies to the real path)
  bank: [0.1, 0.25, 0.5, 1.0]  # s: plain3d time constants of extra classical paths (whole clip) the head mixes
                            # per frame around the prior (needs a prior; [] = off), e.g. [0.1, 0.5, 1.0];
                            # "lowpass:<Hz>" members are zero-phase low-passes (fwstab.smoothing.lowpass)
  bank_per_axis: false      # true: the head outputs K weights per rotation axis (3K) and mixes each axis of the
                            # bank's log-offsets separately (false = one weight per member)
  inputs:
    real_path: true         # feed the head the window's real path (log r_t) and the prior's correction
    path_scale: 4.0         # those rotation vectors (rad) times this
    repaired: false         # feed the head, per frame, the fractions of its interval whose gyro the repair rebuilt
                            # from the video / could not vouch for (stabilize's spans; in training loader.repair's)
    vision: false           # feed the head, per frame pair, the flow-fitted rotation minus the gyro's (rad/s)
    vision_scale: 0.5       # and that rate times this
  correction: false         # also predict a per-frame correction c_t of the real camera (r ⊗ c, not low-passed;
                            # the warp maps from it): the gyro path's error no smoother removes (losses gt_real)
  correction_max_deg: 3.0   # its bound per axis (deg)
window:
  length: 32                # T frames per training window
  stride: 16
  imu_samples: 16           # IMU samples per frame interval (gyro + accelerometer)
  rows: 9                   # rows per frame for the rolling-shutter-aware losses
  use_clean_flow: true
  prior: ${model.prior}     # the windows carry this classical path (see model.prior)
  prior_tau: 0.25           # s, the plain3d / causal prior's time constant
  prior_cutoff_hz: 0.75     # Hz, the lowpass prior's cutoff (auto: chosen per clip, as lowpass's cutoff_hz=auto)
  prior_lookahead: 3        # frames, the causal prior's look-ahead (online: <= 3)
  bank: ${model.bank}       # the windows carry these classical paths too (see model.bank)
loader:
  batch_size: 4
  num_workers: 0
  folds: 1                  # k-fold cross-validation over the training clips (the paper: 8)
  fold: 0
  seed: ${seed}
  repair: false             # repair every clip's gyro from its video first, as fwstab stabilize does (repair=auto)
losses:
  # the paper's five terms, and the supervised ground-truth rate term (synthetic clips only)
  weights: {smoothness: 1.0, distortion: 1.0, protrusion: 1.0, flow_consistency: 1.0, reconstruction: 0.1, gt_jitter: 30.0,
    gt_real: 0.0}           # gt_real: the corrected real camera's error rate (needs model.correction)
  lambda_c0: 1.0
  lambda_c1: 4.0
  beta0_deg: 6.0
  beta1: 100.0
  alpha: 0.85
  horizon: 10
  sigma: 2.5
  fb_weight: 1.0
  lambda_grad: 1.0
  scales: [1.0, 0.5, 0.25]
  zoom: 1.0
  reconstruction_stride: 8    # the image-domain losses use every k-th frame (pair) of a window (cost)
  flow_consistency_stride: 4
  gt_jitter_form: mse         # mse: mean squared rate per window (shaky windows dominate); log: mean log of it
  gt_jitter_eps: 1.0e-4       # (rad/s)^2, the log form's floor
test_after_fit: true        # evaluate the test split with the final weights
clip_scores: true           # ground truth on whole val (and test) clips, no rendering: the model before / after
                            # training beside gyroflow_default and plain3d (printed, metrics.yaml clip_scores_*)
final_eval: true            # stabilize the val clips with the trained model and score them (stability,
                            # distortion, cropping, ground truth) -> TensorBoard final/* and metrics.yaml

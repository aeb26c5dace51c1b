# @package _global_
# The paper's model exactly: a causal LSTM head predicting the correction of the
# real camera, no prior path, no bank, no path inputs, no output smoothing, the unsupervised losses only.
# It loses to the classical smoothers by 15-20 dB (docs/research/paper-model.md); kept for reproduction.
model:
  prior: none
  bank: []
  inputs:
    real_path: false
  head:
    bidirectional: false
    smooth_sigma: 0.0
losses:
  weights:
    gt_jitter: 0.0
ablation: paper

# @package _global_
# The paper's model exactly (issue #12's starting point): a causal LSTM head predicting the correction of the
# real camera, no prior path, no bank, no path inputs, no output smoothing, the unsupervised losses only.
# It loses to the classical smoothers by 15-20 dB (reports/diagnosis-12/README.md); kept for reproduction.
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

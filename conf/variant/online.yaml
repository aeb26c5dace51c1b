# @package _global_
# The online model: every output frame waits for at most 3 frames (50 ms at 60 fps). The prior and the bank
# are the fixed-lag classical smoother (method=causal, look-ahead 3 frames); the attention is causal; the head
# is a causal LSTM fed the inputs of steps t..t+2 (step t+2 holds the flow / IMU of frames t+2 -> t+3); its
# outputs are smoothed by a past-only kernel.
model:
  prior: causal
  fusion:
    lookahead: 0
  head:
    bidirectional: false
    lookahead: 2
    lookahead_mode: stack
    smooth_mode: causal
    smooth_sigma: 3.0
window:
  prior_lookahead: 3
ablation: online

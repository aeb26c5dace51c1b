# LSTM over the fused sequence predicting the virtual camera relative to the real one (SPEC 5.7).
_target_: fwstab.models.heads.LstmHead
_partial_: true
hidden: 128
layers: 2
bidirectional: true        # sees the whole window (offline; false = causal, the paper's)
lookahead: 0              # causal head: the correction of frame t sees the inputs up to frame t+L
lookahead_mode: delay     # delay: read the state after t+L; stack: step t gets the inputs of t..t+L
smooth_sigma: 6.0         # frames: Gaussian low-pass of the head's outputs along time (0 = off)
smooth_mode: gaussian     # gaussian (symmetric, reaches 3 sigma ahead: offline) | causal (past-only exponential)

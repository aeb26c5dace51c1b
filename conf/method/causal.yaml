# The online classical baseline: forward slerp low-pass, then a backward pass over the look-ahead only.
_target_: fwstab.smoothing.causal.Causal
time_constant: 0.25       # s; <= 0 disables smoothing
lookahead: 3              # frames each output frame may wait for (3 = 50 ms at 60 fps; 0 = strictly causal)

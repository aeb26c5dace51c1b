# Ablation: FC layers per step only (no temporal model).
_target_: fwstab.models.heads.FcHead
_partial_: true
hidden: 128
layers: 2
smooth_sigma: 6.0         # frames: Gaussian low-pass of the head's outputs along time (0 = off)
smooth_mode: gaussian     # gaussian (symmetric, reaches 3 sigma ahead: offline) | causal (past-only exponential)

# Dual-branch cross-attention fusion (SPEC 5.6, the paper's Figure 4).
_target_: fwstab.models.fusion.CrossAttentionFusion
_partial_: true
lookahead: null           # null: every step attends to the whole window (offline); L: steps <= t + L (online)

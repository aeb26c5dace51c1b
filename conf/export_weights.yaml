# fwstab export-weights ckpt=<run>/checkpoints/last.ckpt [out=...] [provenance.command="..."]
defaults:
  - hydra: default
  - _self_

ckpt: ???                              # a training checkpoint (fwstab.train's checkpoints/last.ckpt)
out: src/fwstab/weights/full.ckpt      # the weights-only file (a YAML with the provenance is written beside)
provenance: {}                         # free-form: command, commit, data seed, ... (copied into both files)

# fwstab benchmark live-push [clip=<clip folder>] [lookahead=3] [repeats=2]
# The live model's per-frame cost alone (fwstab.benchmark.live_push): one replay's ModelPath calls recorded,
# then replayed on fresh paths of each variant; push ms (median, p99), process CPU ms per frame, each
# variant's path against the first's (deg).
defaults:
  - hydra: default
  - _self_

hydra:
  job:
    name: benchmark_live_push

clip: data/bench/architecture-1280x720-60fps-8s-seed1   # fwstab benchmark live renders it
model_checkpoint: null       # null: the shipped online weights
lookahead: 3
repeats: 2                   # replays per variant (interleaved); the lowest CPU of each is printed
skip: 10                     # frames left out of the push figures (the first windows')
variants: [rerun, kept, together, worker]

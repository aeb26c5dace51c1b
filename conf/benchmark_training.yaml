# fwstab benchmark training [any fwstab.train override, e.g. +ablation=fc_head model.prior=plain3d]
#   Training speed as a tracked figure: iterations/s of the training step (data, forward, losses, backward,
#   optimizer) with every loss on (the paper's last stage), and each part's share of the step's time.
defaults:
  - train
  - _self_

hydra:
  job:
    name: benchmark_training

bench:
  steps: 20          # timed steps (after the warm-up)
  warmup: 3
  stage: -1          # the stage (index into training.stages) whose losses are on; -1 = the last (all losses)

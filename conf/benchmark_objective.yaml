# fwstab benchmark objective [data=<dataset root>] [split=val] ['networks={name: ckpt}'] ['taus=[0.1,0.25,0.5]']
#   [any fwstab train override, e.g. losses.beta0_deg=10]
#   The five training losses (and their weighted total) of candidate paths over a split's windows beside their
#   ground-truth attenuation; with taus, per clip the plain3d time constant the loss prefers against the truth's.
defaults:
  - train
  - _self_

hydra:
  job:
    name: benchmark_objective

split: val                   # the windows scored: train | val | test
networks: null               # name -> fwstab train checkpoint, scored beside the classical candidates
taus: null                   # plain3d time constants (s) for the per-clip picks; null = none
out: null                    # the JSON results; null = benchmark_objective.json in the run's folder

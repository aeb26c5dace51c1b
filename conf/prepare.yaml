# fwstab prepare data=<dataset root>   (SPEC 5.1-5.4: flow, foreground removal, sync; cached)
# Parallel: workers=N (processes on this machine), or a Hydra launcher over shards, e.g.
#   fwstab prepare -m hydra/launcher=joblib data=... num_shards=4 shard=0,1,2,3
#   fwstab prepare -m hydra/launcher=slurm data=... num_shards=64 'shard=range(64)'
defaults:
  - hydra: default
  - motion/flow: dis_fast
  - motion/foreground: kmeans
  - motion/prepare: default
  - _self_

data: ???               # dataset root (dataset.yaml + clips/)
splits: null            # e.g. [train, val]; null = every clip
clips: null             # explicit clip ids; null = all (of the chosen splits)
overwrite: false        # recompute even when the cache is up to date
workers: 1              # clips prepared in parallel processes (0 = one per CPU core)
shard: 0                # this job prepares clips with index % num_shards == shard
num_shards: 1

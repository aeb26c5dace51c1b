# SLURM via submitit (pip install hydra-submitit-launcher); use with -m, e.g.
#   fwstab prepare -m hydra/launcher=slurm data=... num_shards=32 'shard=range(32)'
defaults:
  - submitit_slurm
timeout_min: 120
cpus_per_task: 4
mem_gb: 16
nodes: 1
tasks_per_node: 1
partition: null

# The clips and the sync of the path-level benchmarks (fwstab benchmark paths | oracle | bands | floor), merged
# into their configs: no video is rendered, the clips must be synthetic (ground truth).
data: null                # dataset root (dataset.yaml, clips/); the split below is scored
split: val                # val | train | test | all
clips: null               # clip folders instead of a dataset, e.g. [data/synth-v5/clips/val-000-architecture]
sync: prepared            # prepared: the IMU offset as fwstab stabilize sync=auto takes it (the prepare cache's
                          # estimate; else the method's own preparation or a flow estimate); truth: the clip's true
                          # clock (its offset, or the fault truth's drift and steps)
max_input_jitter: null    # deg/s: only the clips whose input jitter is below it (200: the calm flights)
out: null                 # the JSON results; null = <command>.json in the run's folder (outputs/<command>/<time>)

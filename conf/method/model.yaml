# The trained fusion network (fwstab.train). Without a checkpoint: the shipped weights
# (src/fwstab/weights/full.ckpt, the offline `full` model, rebuilt by `make train-full`); your own run:
#   method=model method.checkpoint=outputs/train/<run>/checkpoints/last.ckpt
_target_: fwstab.methods.model.Model
checkpoint: null
device: cpu
zoom_guard: true      # where the network's path needs more zoom than its prior's, its residual is scaled down
residual: 1.0         # the network's outputs scaled on the rotation's log: 0 = its prior alone (the network
                      # zeroed; no real-camera correction either), 1 = the model

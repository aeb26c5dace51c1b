# The trained fusion network (fwstab.train): give its checkpoint, e.g.
#   method=model method.checkpoint=outputs/train/<run>/checkpoints/last.ckpt
_target_: fwstab.methods.model.ModelMethod
checkpoint: ???
device: cpu

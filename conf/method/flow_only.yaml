# No IMU: the camera path is integrated from optical-flow rotations (drifts), smoothed with `inner`; the warp
# uses the per-frame correction relative to the real camera (drift-free). See fwstab/methods/flow_only.py and
# fwstab/smoothing/flow_only.py.
_target_: fwstab.methods.flow_only.FlowOnly
inner:
  _target_: fwstab.smoothing.gyroflow_default.GyroflowDefault
flow:
  _target_: fwstab.motion.flow.dis.DISFlow
  preset: medium
working_width: 320        # px, frames resized to this width for the flow (aspect kept)
step: 4                   # px stride of the samples of the rotation fit

"""``method=gyroflow_default``: Gyroflow's default speed-adaptive two-pass smoothing
(:class:`fwstab.smoothing.gyroflow.GyroflowDefault`; the config keys are its options)."""

from fwstab.methods.smoother import SmootherMethod
from fwstab.smoothing.gyroflow import GyroflowDefault


class GyroflowDefaultMethod(SmootherMethod):
    smoother_class = GyroflowDefault

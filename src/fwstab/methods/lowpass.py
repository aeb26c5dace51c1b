"""``method=lowpass``: a zero-phase Butterworth low-pass of the camera path
(:class:`fwstab.smoothing.lowpass.LowPass`): a sharper split between intended motion and wing beat than the
exponential smoothers."""

from fwstab.methods.smoother import SmootherMethod
from fwstab.smoothing.lowpass import LowPass


class LowPassMethod(SmootherMethod):
    smoother_class = LowPass

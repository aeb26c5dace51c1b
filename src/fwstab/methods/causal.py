"""``method=causal``: the online classical baseline, a fixed-lag slerp low-pass that waits for at most
``lookahead`` frames (:class:`fwstab.smoothing.causal.FixedLag`)."""

from fwstab.methods.smoother import SmootherMethod
from fwstab.smoothing.causal import FixedLag


class CausalMethod(SmootherMethod):
    smoother_class = FixedLag

"""``method=none``: virtual = real (:class:`fwstab.smoothing.none.Identity`); the warp still undistorts the
lens and removes the rolling-shutter skew."""

from fwstab.methods.smoother import SmootherMethod
from fwstab.smoothing.none import Identity


class NoneMethod(SmootherMethod):
    smoother_class = Identity

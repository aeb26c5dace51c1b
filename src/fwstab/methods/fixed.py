"""``method=fixed``: hold one orientation for the whole clip (:class:`fwstab.smoothing.fixed.Fixed`)."""

from fwstab.methods.smoother import SmootherMethod
from fwstab.smoothing.fixed import Fixed


class FixedMethod(SmootherMethod):
    smoother_class = Fixed

"""``method=plain3d``: forward + backward slerp smoothing with one time constant
(:class:`fwstab.smoothing.plain3d.Plain3D`)."""

from fwstab.methods.smoother import SmootherMethod
from fwstab.smoothing.plain3d import Plain3D


class Plain3DMethod(SmootherMethod):
    smoother_class = Plain3D

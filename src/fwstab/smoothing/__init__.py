"""Classical virtual-camera smoothers behind one interface (SPEC 9); the stabilization methods that use them
are in :mod:`fwstab.methods`.

Every smoother is a :class:`Smoother`: ``smooth(t, q_real) -> q_virtual`` on per-frame mid-row times and real
camera orientations (camera-to-world ``(w, x, y, z)``, see :mod:`fwstab.smoothing.base`). Each is a
stabilization method as it is: ``conf/method/<name>.yaml`` targets the class in ``smoothing/<name>.py``
(CamelCase of the name) and :func:`fwstab.methods.build_method` puts it behind the method contract
(:class:`fwstab.methods.smoother.SmootherMethod`, the one adapter):

- :class:`GyroflowDefault` (``gyroflow_default``): Gyroflow's default speed-adaptive two-pass smoothing;
- :class:`Plain3D` (``plain3d``): forward + backward slerp exponential smoothing, one time constant;
- :class:`LowPass` (``lowpass``): a zero-phase Butterworth low-pass of the path (steeper than the exponential ones);
- :class:`Fixed` (``fixed``): hold one orientation;
- :class:`Causal` (``causal``): the online baseline, a fixed-lag low-pass that waits ``lookahead`` frames;
- :class:`None_` (``none``): virtual = real;
- :mod:`fwstab.smoothing.flow_only`: the IMU-free path integrated from optical-flow rotations, then smoothed.
"""

from fwstab.smoothing.base import Smoother
from fwstab.smoothing.causal import Causal
from fwstab.smoothing.fixed import Fixed
from fwstab.smoothing.flow_only import FlowPath, flow_path, integrate_rotations
from fwstab.smoothing.gyroflow_default import GyroflowDefault
from fwstab.smoothing.lowpass import LowPass
from fwstab.smoothing.none import None_
from fwstab.smoothing.plain3d import Plain3D

__all__ = [
    "Causal",
    "Fixed",
    "FlowPath",
    "GyroflowDefault",
    "LowPass",
    "None_",
    "Plain3D",
    "Smoother",
    "flow_path",
    "integrate_rotations",
]

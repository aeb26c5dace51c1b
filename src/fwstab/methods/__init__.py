"""Stabilization methods, one module per ``conf/method/<name>.yaml`` (SPEC 9), each behind the contract of
:mod:`fwstab.methods.contract`:

- IMU smoothers through one adapter (:class:`~fwstab.methods.smoother.SmootherMethod`): ``gyroflow_default``,
  ``plain3d``, ``lowpass``, ``fixed``, ``none``;
- ``flow_only`` (no IMU: the path from optical flow), ``model`` (a trained fusion-network checkpoint),
  ``optimal`` (the crop-budgeted path, :mod:`fwstab.methods.optimal`);
- the horizon lock, a post-step on any IMU method's plan (:mod:`fwstab.methods.horizon`);
- ``vidstab``: ffmpeg's vid.stab, an :class:`~fwstab.methods.contract.ExternalMethod` (its own warp and zoom).

Method modules are imported only when their method is built (``model`` brings the network and Lightning's
checkpoint reading, ``flow_only`` the optical flow).
"""

from __future__ import annotations

import re
from typing import Any

from hydra.utils import instantiate

from fwstab.errors import FwstabError, InputError
from fwstab.methods.contract import (
    ExternalJob,
    ExternalMethod,
    Method,
    PlanContext,
    RealPath,
    WarpPlan,
    require_method,
)


def build_method(node: Any) -> Method | ExternalMethod:
    """The method a ``method`` config node (``_target_`` + options) describes; anything that is neither a
    :class:`Method` nor an :class:`ExternalMethod` is refused."""
    from hydra.errors import InstantiationException
    from omegaconf import MissingMandatoryValue

    try:
        obj = instantiate(node)
    except MissingMandatoryValue as err:
        key = str(getattr(err, "full_key", "") or "?").split(".")[-1]
        raise InputError(None, f"method.{key}: a value is required (pass method.{key}=...)") from None
    except InstantiationException as err:
        cause = err.__cause__ or err.__context__
        if isinstance(cause, FwstabError):
            raise cause from None
        bad = re.search(r"unexpected keyword argument '(\w+)'", str(cause or err))
        if isinstance(cause, TypeError) and bad:
            target = str(getattr(node, "get", lambda *_: None)("_target_") or "the method").rsplit(".", 1)[-1]
            raise InputError(None, f"method.{bad.group(1)}: not an option of {target} (conf/method/)") from None
        raise
    return require_method(obj)


__all__ = ["ExternalJob", "ExternalMethod", "Method", "PlanContext", "RealPath", "WarpPlan", "build_method"]

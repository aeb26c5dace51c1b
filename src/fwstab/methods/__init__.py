"""Stabilization methods, one module per ``conf/method/<name>.yaml`` (SPEC 9), each behind the contract of
:mod:`fwstab.methods.contract`:

- the classical IMU smoothers (``gyroflow_default``, ``plain3d``, ``lowpass``, ``causal``, ``fixed``, ``none``):
  each config targets its :class:`~fwstab.smoothing.base.Smoother` in ``fwstab/smoothing/<name>.py`` and
  :func:`build_method` puts it behind the contract through the one adapter,
  :class:`~fwstab.methods.smoother.SmootherMethod`;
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
from fwstab.methods.smoother import SmootherMethod
from fwstab.smoothing.base import Smoother


def build_method(node: Any) -> Method | ExternalMethod:
    """The method a ``method`` config node (``_target_`` + options) describes; anything that is neither a
    :class:`Method` nor an :class:`ExternalMethod` is refused."""
    from hydra.errors import InstantiationException
    from omegaconf import MissingMandatoryValue

    _check_numbers(node)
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
        if isinstance(cause, ValueError):  # a value the method's constructor refused: one line, not a traceback
            target = str(getattr(node, "get", lambda *_: None)("_target_") or "the method").rsplit(".", 1)[-1]
            raise InputError(None, f"method ({target}): {cause}") from None
        raise
    if isinstance(obj, Smoother):
        obj = SmootherMethod(obj)
    return require_method(obj)


def _check_numbers(node: Any) -> None:
    """Refuse, naming the key, a method option given as text where the method's constructor takes a number
    (``method.time_constant=abc``), before the constructor turns it into an anonymous conversion error, or
    anything but true / false where it takes a flag (``method.zoom_guard=abc``, which ``bool()`` would read as
    true). A class's ``WORD_OPTIONS`` (``{key: (word, ...)}``) names the words a numeric option also takes
    (``lowpass``'s ``cutoff_hz=auto``)."""
    import inspect

    from hydra.utils import get_class

    try:
        cls = get_class(str(node.get("_target_")))
    except Exception:  # an unknown target is reported by instantiate itself
        return
    try:
        params = inspect.signature(cls.__init__).parameters
    except (TypeError, ValueError):
        return
    for key, value in node.items():
        p = params.get(str(key))
        if p is not None and isinstance(p.default, bool) and not isinstance(value, bool):
            raise InputError(None, f"method.{key} must be true or false, got {value!r}")
        if p is None or isinstance(p.default, bool) or not isinstance(p.default, (int, float)):
            continue
        words = getattr(cls, "WORD_OPTIONS", {}).get(str(key), ())  # a number or one of these words
        if value in words:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            also = "".join(f" or {w!r}" for w in words)
            raise InputError(None, f"method.{key} must be a number{also}, got {value!r}")


__all__ = [
    "ExternalJob",
    "ExternalMethod",
    "Method",
    "PlanContext",
    "RealPath",
    "SmootherMethod",
    "WarpPlan",
    "build_method",
]

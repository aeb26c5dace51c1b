"""TEMPORARY shim: the windows moved to :mod:`fwstab.training.windows`.

Only ``smoothing/model.py`` still imports this path (its owner switches it to ``fwstab.training.windows``);
delete this file then. It breaks the layering (``data`` importing ``training``) and nothing else may use it.
"""

from fwstab.training.windows import ClipWindows, WindowConfig  # noqa: F401

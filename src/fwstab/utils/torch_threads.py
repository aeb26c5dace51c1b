"""torch's intra-op thread count for a process that may never load torch.

The apps run torch on one thread (:func:`fwstab.apps.hydra_app.hydra_app`), but a classical stabilize run never
imports it (~0.75 s of a start): :func:`limit_torch_threads` sets the count at once when torch is loaded, else
when something first imports it (an import hook that wraps torch's loader and removes itself).
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import sys
from types import ModuleType
from typing import Any


def limit_torch_threads(n: int) -> None:
    """``torch.set_num_threads(n)`` now if torch is imported, else right after its import."""
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(int(n))
        return
    for finder in sys.meta_path:
        if isinstance(finder, _OnTorchImport):
            finder.n = int(n)
            return
    sys.meta_path.insert(0, _OnTorchImport(int(n)))


class _OnTorchImport(importlib.abc.MetaPathFinder):
    """Finds nothing itself: for ``torch`` it asks the other finders and wraps the loader they give."""

    def __init__(self, n: int) -> None:
        self.n = n

    def find_spec(self, name: str, path: Any = None, target: ModuleType | None = None):
        if name != "torch":
            return None
        sys.meta_path.remove(self)  # once, and the search below does not come back here
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            spec.loader = _ThenSetThreads(spec.loader, self.n)
        return spec


class _ThenSetThreads(importlib.abc.Loader):
    """torch's own loader (every other attribute is its), setting the thread count once the module ran."""

    def __init__(self, loader: importlib.abc.Loader, n: int) -> None:
        self._loader, self._n = loader, n

    def __getattr__(self, name: str) -> Any:
        return getattr(self._loader, name)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        module.set_num_threads(self._n)

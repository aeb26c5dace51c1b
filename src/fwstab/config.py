"""Config helpers shared by the Hydra apps: typed dataclasses from (partial) config nodes."""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, TypeVar

from omegaconf import DictConfig, OmegaConf

from fwstab.errors import InputError

T = TypeVar("T")


def to_dataclass(cls: type[T], node: Any, where: str = "config") -> T:
    """Build dataclass ``cls`` from a mapping, recursively; unknown keys raise :class:`InputError` naming
    ``where`` and the key (a config typo never passes silently). Lists become tuples for tuple fields."""
    if isinstance(node, DictConfig):
        node = OmegaConf.to_container(node, resolve=True)
    node = dict(node or {})
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = set(node) - set(fields)
    if unknown:
        raise InputError(None, f"{where}: unknown key(s) {sorted(unknown)}; known: {sorted(fields)}")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for k, v in node.items():
        hint = hints.get(k)
        if dataclasses.is_dataclass(hint) and isinstance(v, dict):
            kwargs[k] = to_dataclass(hint, v, f"{where}.{k}")
        elif isinstance(v, list) and typing.get_origin(hint) is tuple:
            kwargs[k] = tuple(v)
        else:
            kwargs[k] = _scalar(hint, v, f"{where}.{k}")
    return cls(**kwargs)


def _scalar(hint: Any, v: Any, where: str) -> Any:
    """``v`` checked against a plain ``int`` / ``float`` / ``bool`` field (or its Optional): an int field takes
    an integral number, a float field any number (as float), a bool field a boolean; other hints pass."""
    args = typing.get_args(hint)
    if v is None and type(None) in args:
        return v
    base = next((a for a in args if a is not type(None)), None) if len(args) == 2 and type(None) in args else hint
    if base is bool:
        if not isinstance(v, bool):
            raise InputError(None, f"{where} must be true or false, got {v!r}")
    elif base is int:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or float(v) != int(v):
            raise InputError(None, f"{where} must be an integer, got {v!r}")
        return int(v)
    elif base is float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(None, f"{where} must be a number, got {v!r}")
        return float(v)
    return v


_PLAIN = (type(None), bool, int, float, str)


def _plain_value(v: Any, where: str, path: Any) -> Any:
    """``v`` when it is plain data (None, bool, number, string, lists / mappings of those), else an error."""
    if isinstance(v, str):
        if "${" in v:
            raise InputError(path, f"{where}: interpolations are not allowed in stored configs ({v[:60]!r})")
        return v
    if isinstance(v, _PLAIN):
        return v
    if isinstance(v, (list, tuple)):
        return [_plain_value(x, f"{where}[{i}]", path) for i, x in enumerate(v)]
    if isinstance(v, dict):
        if any(str(k).startswith("_") and str(k).endswith("_") for k in v):
            raise InputError(path, f"{where}: a nested component or Hydra key is not allowed ({sorted(map(str, v))})")
        return {str(k): _plain_value(x, f"{where}.{k}", path) for k, x in v.items()}
    raise InputError(path, f"{where}: {type(v).__name__} values are not allowed in a stored config")


def build_component(
    node: Any, packages: tuple[str, ...], where: str, path: Any = None, base: type | None = None, partial: bool = False
) -> Any:
    """Build one component from a config node that came from a file (a checkpoint): data, never a program.

    Unlike Hydra's ``instantiate``, nothing named by the node is called unless all of this holds (else an
    :class:`InputError` naming ``path`` and ``where``, before anything is imported or called):
    ``_target_`` is ``<module>.<Class>`` with the module inside one of ``packages`` (e.g. ``fwstab.models``)
    and the class defined in that module (not a name it imported), a subclass of ``base`` when given; no
    other ``_..._`` key (``_args_``, ``_recursive_``, ``_convert_``; ``_partial_: true`` exactly where
    ``partial`` says the schema has a partial, which then returns a ``functools.partial`` of the class); every
    argument is plain data (no nested ``_target_``, no interpolation) and a parameter of the class's
    ``__init__``."""
    import importlib
    import inspect
    import re

    if isinstance(node, DictConfig):  # a live config (the user's own): its interpolations are resolved first
        node = OmegaConf.to_container(node, resolve=True)
    if not isinstance(node, dict) or not isinstance(node.get("_target_"), str):
        raise InputError(path, f"{where}: a component must be a mapping with a _target_")
    target = node["_target_"]
    mod_name, _, cls_name = target.rpartition(".")
    ok_pkg = any(mod_name == p or mod_name.startswith(p + ".") for p in packages)
    names_ok = re.fullmatch(r"[a-z_][a-z0-9_.]*", mod_name) and re.fullmatch(r"[A-Z][A-Za-z0-9]*", cls_name)
    if not (ok_pkg and names_ok):
        raise InputError(
            path, f"{where}: _target_ {target!r} is not one of fwstab's components ({', '.join(packages)})"
        )
    special = {"_target_", "_partial_"} if partial else {"_target_"}
    extra = [k for k in node if k not in special and str(k).startswith("_")]
    if extra:
        raise InputError(path, f"{where}: key(s) {sorted(map(str, extra))} are not allowed in a stored config")
    if partial and node.get("_partial_") is not True:
        raise InputError(path, f"{where}: this component is stored as a partial (_partial_: true)")
    kwargs = {str(k): _plain_value(v, f"{where}.{k}", path) for k, v in node.items() if k not in special}
    try:
        module = importlib.import_module(mod_name)
    except ImportError:
        raise InputError(path, f"{where}: _target_ {target!r}: no such module") from None
    cls = getattr(module, cls_name, None)
    if not inspect.isclass(cls) or cls.__module__ != mod_name or (base is not None and not issubclass(cls, base)):
        raise InputError(path, f"{where}: _target_ {target!r} is not one of fwstab's components")
    params = inspect.signature(cls.__init__).parameters
    if not any(p.kind is p.VAR_KEYWORD for p in params.values()):
        unknown = sorted(set(kwargs) - set(params) - {"self"})
        if unknown:
            raise InputError(path, f"{where}: unknown argument(s) {unknown} for {target}")
    try:
        if partial:
            import functools

            return functools.partial(cls, **kwargs)
        return cls(**kwargs)
    except (TypeError, ValueError) as err:
        raise InputError(path, f"{where}: {target}: {err}") from None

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

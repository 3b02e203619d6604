"""Nested config dataclasses to and from JSON-ready dicts (the saved `config.json` of a run).

`to_dict` is `dataclasses.asdict`; `from_dict(cls, data, where)` rebuilds the tree: nested dataclasses by
their field types, JSON lists back into tuples (every sequence field of a dextag config is a tuple), and an
unknown or mistyped key is a one-line `DextagError` naming `where` and the key path.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, TypeVar

from dextag.errors import DextagError

T = TypeVar("T")


def to_dict(obj) -> dict:
    return dataclasses.asdict(obj)


def _tuples(value):
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def _dataclass_of(hint) -> type | None:
    """The dataclass in a field type (`X`, `X | None`, `Optional[X]`), else None."""
    if dataclasses.is_dataclass(hint):
        return hint
    for arg in typing.get_args(hint):
        if dataclasses.is_dataclass(arg):
            return arg
    return None


def from_dict(cls: type[T], data: Any, where: str, path: str = "") -> T:
    if not isinstance(data, dict):
        raise DextagError(f"{where}:{path or '/'}: expected an object of {cls.__name__} fields, "
                          f"found {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - names)
    if unknown:
        raise DextagError(f"{where}:{path}{unknown[0]}: unknown config field (expected one of {', '.join(sorted(names))})")
    kwargs = {}
    for name, value in data.items():
        sub = _dataclass_of(hints[name])
        if sub is not None and value is not None:
            kwargs[name] = from_dict(sub, value, where, f"{path}{name}.")
        else:
            kwargs[name] = _tuples(value)
    try:
        return cls(**kwargs)
    except TypeError as err:
        raise DextagError(f"{where}:{path or '/'}: expected {cls.__name__} fields, found {err}") from None

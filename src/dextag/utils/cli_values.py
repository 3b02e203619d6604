"""argparse value types that refuse a bad value with the one-line `DextagError` (exit 2), not argparse's usage box."""

from __future__ import annotations

import math

from dextag.errors import DextagError


def positive_int(text: str) -> int:
    """An integer >= 1 (frame, step, env counts)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise DextagError(f"expected a positive integer, found {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (masses, sizes, rates)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise DextagError(f"expected a finite positive number, found {text!r}")
    return value


def named(type_func, flag: str):
    """`type_func` whose error names the flag (`--frames: expected a positive integer, found '-5'`)."""
    def parse(text: str):
        try:
            return type_func(text)
        except DextagError as err:
            raise DextagError(f"{flag}: {err}") from None
    parse.__name__ = type_func.__name__
    return parse


"""Lazy import of a command's module: a module that is missing from the install is a one-line error."""

from __future__ import annotations

import importlib
from types import ModuleType

from dextag.errors import DextagError


def import_command(module_name: str, label: str) -> ModuleType:
    """Import `module_name`; if it (not one of its own imports) is missing, raise a DextagError naming `label`."""
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        if err.name and module_name.startswith(err.name):
            raise DextagError(f"{label} is not available in this install ({module_name} missing)") from None
        raise

"""The memory budget: sizes a file *declares* (HDF5 shapes x dtype, pickled containers, tensor views) are
checked against it before anything is allocated, so a tiny hostile file cannot exhaust the machine.

Default: `DEFAULT_FRACTION` of the physical memory (and of the address-space limit, when one is set);
`DEXTAG_MEMORY_BUDGET` overrides it (bytes, or with a K/M/G/T suffix, e.g. `2G`).
"""

from __future__ import annotations

import os
import re
import resource

from dextag.errors import DextagError

ENV_VAR = "DEXTAG_MEMORY_BUDGET"
DEFAULT_FRACTION = 0.5
_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def _parse(text: str) -> int:
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([KMGT]?)i?B?\s*", text, re.IGNORECASE)
    if not m or float(m.group(1)) <= 0:
        raise DextagError(f"{ENV_VAR}: expected a positive size such as 2G or 500M, found {text!r}")
    return int(float(m.group(1)) * _UNITS[m.group(2).upper()])


def memory_budget() -> int:
    """Bytes one input may make us allocate (module docstring)."""
    if os.environ.get(ENV_VAR):
        return _parse(os.environ[ENV_VAR])
    physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    limit = resource.getrlimit(resource.RLIMIT_AS)[0]
    if limit != resource.RLIM_INFINITY:
        physical = min(physical, limit)
    return int(DEFAULT_FRACTION * physical)


def human(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024 or unit == "TiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} TiB"


def check_allocation(nbytes: float, where: str, what: str = "data") -> None:
    """Raise `DextagError` when `nbytes` (what reading `where` would allocate) exceeds the budget."""
    budget = memory_budget()
    if nbytes > budget:
        raise DextagError(f"{where}: expected {what} within the memory budget of {human(budget)} ({ENV_VAR}), "
                          f"found {human(nbytes)} declared")

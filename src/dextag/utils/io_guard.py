"""The input/output guard of every command that writes: an output must not be (or resolve to) one of the
command's inputs, must not be a directory (or, for a folder output, a file), and must lie in a writable folder
under a name the file system accepts. Each refusal is a one-line `DextagError` naming the output, before
anything is read or written.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from dextag.errors import DextagError

NAME_MAX = 255  # bytes of one path component (ext4, xfs, btrfs, tmpfs)


def _same(a: Path, b: Path) -> bool:
    if a.resolve() == b.resolve():
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)  # hard links, bind mounts
    except OSError:
        return False


def _existing_ancestor(path: Path) -> Path:
    for parent in path.resolve().parents:
        if parent.exists():
            return parent
    return Path("/")


def check_output(out: str | os.PathLike, inputs: Iterable[str | os.PathLike | None] = (), *,
                 folder: bool = False, flag: str = "--out") -> Path:
    """`out` if it is a safe place to write (module docstring); `folder`: the output is a directory."""
    out = Path(out)
    for inp in inputs:
        if inp is not None and str(inp) and _same(out, Path(inp)):
            raise DextagError(f"{out}: expected an output ({flag}) different from every input, found the input {inp}")
    if len(out.name.encode()) > NAME_MAX:
        raise DextagError(f"{out}: expected a file name of at most {NAME_MAX} bytes ({flag}), "
                          f"found {len(out.name.encode())}")
    if out.exists() and out.is_dir() != folder:
        raise DextagError(f"{out}: expected {'a folder' if folder else 'a file path'} ({flag}), "
                          f"found {'a directory' if out.is_dir() else 'a file'}")
    parent = _existing_ancestor(out)
    if not parent.is_dir():
        raise DextagError(f"{out}: expected an output ({flag}) inside a folder, found it under the file {parent}")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise DextagError(f"{out}: expected a writable folder for the output ({flag}), found {parent} not writable")
    return out


def check_inputs_exist(paths: Iterable[str | os.PathLike | None], what: str = "an input file") -> None:
    """Every path names an existing file (one line for the first that does not)."""
    for p in paths:
        if p is None:
            continue
        p = Path(p)
        if not p.is_file():
            raise DextagError(f"{p}: expected {what}, found {'a directory' if p.is_dir() else 'no such file'}")

"""Reading JSON we did not write: one-line `DextagError`s for unreadable, malformed or absurdly nested text."""

from __future__ import annotations

import json
import os
from pathlib import Path

from dextag.errors import DextagError

MAX_BYTES = 64 * 2**20  # a config, manifest or split file is kilobytes; more is not one of ours


def loads_json(text: str | bytes, where: str, what: str = "JSON") -> object:
    try:
        return json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DextagError(f"{where}: expected {what}, found invalid JSON ({getattr(err, 'msg', err)})") from None
    except RecursionError:
        raise DextagError(f"{where}: expected {what}, found JSON nested too deeply") from None


def read_json(path: str | os.PathLike, what: str = "a JSON file") -> object:
    path = Path(path)
    try:
        if path.stat().st_size > MAX_BYTES:
            raise DextagError(f"{path}: expected {what} under {MAX_BYTES // 2**20} MiB, found {path.stat().st_size} bytes")
        text = path.read_bytes()
    except OSError as err:
        raise DextagError(f"{path}: expected {what}, found {err.strerror or err}") from None
    return loads_json(text, str(path), what)

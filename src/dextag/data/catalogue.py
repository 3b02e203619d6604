"""The object catalogue stored in a dataset: object name -> JSON-able spec (primitive params or a mesh).

Entries: `{"kind": "builtin"}` = the procedural object of the same name in `dextag.assets.objects`;
`{"kind": "mesh", "path": "…", "scale": 1.0}`; `{"kind": "primitive", "parts": […]}` (assets `Part` fields).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

from dextag.errors import DextagError
from dextag.utils.json_file import read_json

BUILTIN_OBJECTS = ("pen", "hammer", "cup", "spoon", "stick")  # = dextag.assets.objects.OBJECTS
KINDS = ("builtin", "mesh", "primitive")


def default_catalogue(objects: Iterable[str], where: str = "catalogue") -> dict[str, dict]:
    """Builtin entries for `objects`; raises `DextagError` for a name that is not a builtin object."""
    objects = set(objects)
    unknown = sorted(objects - set(BUILTIN_OBJECTS))
    if unknown:
        raise DextagError(f"{where}: expected objects in {', '.join(BUILTIN_OBJECTS)} (or a --catalogue file), "
                          f"found {', '.join(unknown)}")
    return {name: {"kind": "builtin"} for name in sorted(objects)}


def check_catalogue(catalogue: object, where: str) -> list[str]:
    """Problems with a catalogue mapping, one line each."""
    if not isinstance(catalogue, dict):
        return [f"{where}: expected an object name -> spec mapping, found {type(catalogue).__name__}"]
    problems = []
    for name, spec in catalogue.items():
        if not isinstance(spec, dict) or spec.get("kind") not in KINDS:
            problems.append(f"{where}/{name}: expected a spec with kind in {', '.join(KINDS)}, found {spec!r:.60}")
        elif spec["kind"] == "builtin" and name not in BUILTIN_OBJECTS:
            problems.append(f"{where}/{name}: expected a builtin object in {', '.join(BUILTIN_OBJECTS)}, found {name}")
    return problems


def load_catalogue(path: str | Path) -> dict[str, dict]:
    """Read a catalogue JSON file `{name: spec}`; raises `DextagError` on bad content."""
    catalogue = read_json(path, "a catalogue JSON file")
    problems = check_catalogue(catalogue, str(path))
    if problems:
        raise DextagError(problems[0])
    return catalogue

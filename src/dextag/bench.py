"""`dextag bench <what>`: each benchmark lives beside the code it measures."""

from __future__ import annotations

import importlib

from dextag.errors import DextagError

BENCHES = {
    "sim": "dextag.sim.bench",
    "env": "dextag.envs.bench",
    "retarget": "dextag.retarget.bench",
    "ppo": "dextag.rl.bench",
    "camera": "dextag.sensors.bench",
}


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in BENCHES:
        raise DextagError(f"bench: expected one of {', '.join(BENCHES)}, found {argv[0] if argv else 'nothing'}")
    return importlib.import_module(BENCHES[argv[0]]).main(argv[1:])

"""The object description both the MuJoCo geoms and the signed-distance query are built from: `ObjectSpec`, a
list of convex `Part`s in the object frame (`assets.objects` holds the catalogue, `assets.mesh` the mesh objects).

`Part.size` uses MuJoCo's size semantics: sphere (r,), capsule/cylinder (r, half-length) along the part's z, box
(half-x, half-y, half-z), grid (half-extents of the SDF box; `grid` names the `.npz` with the SDF samples and
convex hulls).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from dextag.errors import DextagError

PART_TYPES = ("capsule", "cylinder", "box", "sphere", "grid")
_IDENTITY = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Part:
    """One convex piece of an object, in the object frame (m, quat wxyz)."""

    type: str
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = _IDENTITY
    grid: str | None = None  # path of the SDF/hull `.npz` (type "grid" only)
    mass: float | None = None  # kg; None: a share of the object's remaining mass by volume

    def __post_init__(self):
        if self.type not in PART_TYPES:
            raise DextagError(f"Part:type: expected one of {', '.join(PART_TYPES)}, found {self.type!r}")

    def volume(self) -> float:
        """m^3 of the primitive (the SDF box volume for grids)."""
        s = self.size
        if self.type == "sphere":
            return 4 / 3 * math.pi * s[0] ** 3
        if self.type == "capsule":
            return math.pi * s[0] ** 2 * 2 * s[1] + 4 / 3 * math.pi * s[0] ** 3
        if self.type == "cylinder":
            return math.pi * s[0] ** 2 * 2 * s[1]
        return 8 * s[0] * s[1] * s[2]


@dataclass(frozen=True)
class ObjectSpec:
    """A catalogue entry. `symmetry_axis` (object frame) is the axis whose rotation the task ignores."""

    name: str
    mass: float  # kg, total
    parts: list[Part]
    rest_height: float  # m, object origin above the table when resting with identity orientation
    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)  # sliding, torsional, rolling
    symmetry_axis: tuple[float, float, float] | None = None
    # m, object frame: the point the tool does its job with (the pen's writing tip); None: no such point. The
    # tracking env's tool-point reward and limit follow it (`TrackingEnvConfig.rewards.tool_point`)
    functional_point: tuple[float, float, float] | None = None
    # the human hand's grip effort in the synthetic demos' physics (`synth.replay.squeeze_offsets`): weight of the pad's
    # inward surface normal against the direction to the other held pads (None: `ReplayConfig.squeeze_normal`)
    squeeze_normal: float | None = None
    extras: dict = field(default_factory=dict)

    def part_masses(self) -> list[float]:
        """kg per part: fixed masses first, the rest of `mass` shared by volume."""
        fixed = sum(p.mass for p in self.parts if p.mass is not None)
        free_volume = sum(p.volume() for p in self.parts if p.mass is None)
        rest = max(self.mass - fixed, 0.0)
        return [p.mass if p.mass is not None else rest * p.volume() / free_volume for p in self.parts]

"""Object catalogue: primitive `Part` lists that build both the MuJoCo geoms and the signed-distance query.

Each object is described in its own frame; with the identity orientation and the origin `rest_height`
above the table, it rests on the table (z = 0). Shapes and masses are everyday-object estimates (issue 3:
marker pen 14 mm x 140 mm, 15 g; hammer 0.35-0.5 kg). `Part.size` uses MuJoCo's size semantics:
sphere (r,), capsule/cylinder (r, half-length) along the part's z, box (half-x, half-y, half-z),
grid (half-extents of the SDF box; `grid` names the `.npz` with the SDF samples and convex hulls).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from dextag.errors import DextagError

PART_TYPES = ("capsule", "cylinder", "box", "sphere", "grid")
OBJECTS = ("pen", "hammer", "cup", "spoon", "stick")

_ALONG_X = (math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)  # rotates a part's z axis onto object x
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
    extras: dict = field(default_factory=dict)

    def part_masses(self) -> list[float]:
        """kg per part: fixed masses first, the rest of `mass` shared by volume."""
        fixed = sum(p.mass for p in self.parts if p.mass is not None)
        free_volume = sum(p.volume() for p in self.parts if p.mass is None)
        rest = max(self.mass - fixed, 0.0)
        return [p.mass if p.mass is not None else rest * p.volume() / free_volume for p in self.parts]


def _catalogue() -> dict[str, ObjectSpec]:
    return {
        # marker pen: 14 mm x 140 mm, 15 g, lying along object x
        "pen": ObjectSpec("pen", 0.015, [Part("cylinder", (0.007, 0.07), quat=_ALONG_X)], rest_height=0.007,
                          symmetry_axis=(1.0, 0.0, 0.0)),
        # hammer: 26 cm wooden handle (30 mm) + steel head across it; 0.45 kg, head 0.35 kg
        "hammer": ObjectSpec("hammer", 0.45, [
            Part("cylinder", (0.015, 0.13), quat=_ALONG_X, mass=0.10),
            Part("box", (0.02, 0.055, 0.015), pos=(0.125, 0.0, 0.0), mass=0.35),
        ], rest_height=0.015),
        # mug: 80 mm x 100 mm body + side handle; 0.25 kg; standing upright
        "cup": ObjectSpec("cup", 0.25, [
            Part("cylinder", (0.04, 0.05)),
            Part("box", (0.012, 0.006, 0.03), pos=(0.05, 0.0, 0.0)),
        ], rest_height=0.05),
        # spoon: 12 cm flat handle + round bowl, 40 g
        "spoon": ObjectSpec("spoon", 0.04, [
            Part("box", (0.06, 0.006, 0.002), pos=(-0.035, 0.0, 0.0)),
            Part("cylinder", (0.02, 0.004), pos=(0.045, 0.0, 0.0)),
        ], rest_height=0.004),
        # stick: 24 mm x 300 mm wooden dowel, 80 g
        "stick": ObjectSpec("stick", 0.08, [Part("cylinder", (0.012, 0.15), quat=_ALONG_X)], rest_height=0.012,
                            symmetry_axis=(1.0, 0.0, 0.0)),
    }


def get_object(name: str) -> ObjectSpec:
    """The catalogue entry for `name` (one of `OBJECTS`), or a mesh file path (`.obj/.stl/.ply`)."""
    catalogue = _catalogue()
    if name in catalogue:
        return catalogue[name]
    if name.lower().endswith((".obj", ".stl", ".ply")):
        return load_mesh_object(name)
    raise DextagError(f"object:name: expected one of {', '.join(OBJECTS)} or a .obj/.stl/.ply file, found {name!r}")


def load_mesh_object(path, **kwargs) -> ObjectSpec:
    """A mesh object: coacd convex hulls + an SDF grid, cached by mesh hash (see `assets.mesh`)."""
    from dextag.assets.mesh import load_mesh_object as _load

    return _load(path, **kwargs)

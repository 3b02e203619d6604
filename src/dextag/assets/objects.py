"""Object catalogue: primitive `Part` lists that build both the MuJoCo geoms and the signed-distance query.

Each object is described in its own frame; with the identity orientation and the origin `rest_height`
above the table, it rests on the table (z = 0). Shapes and masses are everyday-object estimates (issue 3:
marker pen 14 mm x 140 mm, 15 g; hammer 0.35-0.5 kg). `Part.size` uses MuJoCo's size semantics:
sphere (r,), capsule/cylinder (r, half-length) along the part's z, box (half-x, half-y, half-z),
grid (half-extents of the SDF box; `grid` names the `.npz` with the SDF samples and convex hulls).
"""

from __future__ import annotations

import math

from dextag.assets.mesh import load_mesh_object
from dextag.assets.object_spec import ObjectSpec, Part
from dextag.errors import DextagError

OBJECTS = ("pen", "hammer", "cup", "spoon", "stick")

_ALONG_X = (math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)  # rotates a part's z axis onto object x


def _catalogue() -> dict[str, ObjectSpec]:
    return {
        # marker pen: 14 mm x 140 mm, 15 g, lying along object x
        "pen": ObjectSpec("pen", 0.015, [Part("cylinder", (0.007, 0.07), quat=_ALONG_X)], rest_height=0.007,
                          symmetry_axis=(1.0, 0.0, 0.0), functional_point=(0.07, 0.0, 0.0)),  # the tip: one end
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
        # spoon: 12 cm handle (12 mm x 8 mm, a wooden spoon's) resting on the table + round bowl, 40 g. The 4 mm handle
        # floated 2 mm above the table and put the human pads' (r ~9.5 mm) contacts 33 deg below its top edges; at 8 mm
        # they sit 13-25 deg below them. Its pinch squeezes along the line between the pads (squeeze_normal 0): pressing
        # along their normals pushes it down, which the pads' friction then has to hold as well
        "spoon": ObjectSpec("spoon", 0.04, [
            Part("box", (0.06, 0.006, 0.004), pos=(-0.035, 0.0, 0.0)),
            Part("cylinder", (0.02, 0.004), pos=(0.045, 0.0, 0.0)),
        ], rest_height=0.004, squeeze_normal=0.0),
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

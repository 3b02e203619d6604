"""`dextag scene show|mesh`: render the scene offscreen (`assets.render`, with `--points` the tactile points of
`tactile.points_plot`); check (and cache) a mesh object (`assets.mesh`). Above both packages: it draws one on the other."""

from __future__ import annotations

import argparse

from dextag.assets.mesh import MeshConfig, load_mesh_object, validate_mesh
from dextag.assets.render import render_scene
from dextag.errors import DextagError
from dextag.tactile.points_plot import points_overlay
from dextag.utils.atomic import atomic_path
from dextag.utils.cli_values import named, positive_float
from dextag.utils.io_guard import check_output

OBJECT_SIZE = (0.002, 1.0)  # m, the longest side of a hand-held object (a bigger one is in mm or another unit)
OBJECT_MASS = (1e-3, 20.0)  # kg, what the hand can hold


def check_mesh_object(path: str, mass: float | None) -> None:
    """The mesh's size and its mass (given, or volume x density) within what a hand can hold: one line each."""
    mesh = validate_mesh(path)
    extent = float(max(mesh.extents))
    if not OBJECT_SIZE[0] <= extent <= OBJECT_SIZE[1]:
        raise DextagError(f"{path}: expected an object {OBJECT_SIZE[0]:g}..{OBJECT_SIZE[1]:g} m long (metres), "
                          f"found {extent:.3g}")
    kg = mass if mass is not None else float(mesh.volume) * MeshConfig().density
    if not OBJECT_MASS[0] <= kg <= OBJECT_MASS[1]:
        raise DextagError(f"{path}: expected a mass of {OBJECT_MASS[0]:g}..{OBJECT_MASS[1]:g} kg"
                          f"{' (--mass)' if mass is not None else ' (volume x density)'}, found {kg:.3g}")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dextag scene", description="robot and scene models")
    sub = parser.add_subparsers(dest="command", required=True)
    show = sub.add_parser("show", help="offscreen render of the scene, home or grasp pose (MUJOCO_GL=egl|osmesa)")
    show.add_argument("--object", default="pen", help="catalogue name (pen, hammer, cup, spoon, stick) or a mesh file")
    show.add_argument("--points", action="store_true", help="draw the tactile sample points, coloured by pixel")
    show.add_argument("--camera", default="overview", choices=("overview", "closeup", "palm"))
    show.add_argument("--pose", default="home", choices=("home", "grasp"), help="grasp: end of the scripted lift")
    show.add_argument("--width", type=int, default=960)
    show.add_argument("--height", type=int, default=720)
    show.add_argument("--seed", type=int, default=0, help="unused (the scene is deterministic); kept for uniformity")
    show.add_argument("--out", required=True, help="PNG path")
    mesh = sub.add_parser("mesh", help="validate a mesh, decompose it (coacd) and build its SDF grid (cached)")
    mesh.add_argument("file")
    mesh.add_argument("--mass", type=named(positive_float, "--mass"), default=None,
                      help="kg (default: volume x 700 kg/m^3)")
    return parser


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    if args.command == "mesh":
        check_mesh_object(args.file, args.mass)
        spec = load_mesh_object(args.file, mass=args.mass)
        print(f"{args.file}: ok, mass {spec.mass:.4f} kg, volume {spec.extras['volume'] * 1e6:.1f} cm^3, "
              f"rest height {spec.rest_height:.4f} m, cache {spec.extras['cache']}")
        return 0
    if not 16 <= args.width <= 1280 or not 16 <= args.height <= 960:
        raise DextagError(f"--width/--height: expected 16..1280 x 16..960 pixels, found {args.width} x {args.height}")
    check_output(args.out)
    import mediapy

    image = render_scene(args.object, camera=args.camera, width=args.width, height=args.height, pose=args.pose,
                         overlay=points_overlay if args.points else None)
    with atomic_path(args.out, suffix=".png") as tmp:
        mediapy.write_image(tmp, image, fmt="png")
    print(f"wrote {args.out} ({args.width}x{args.height})")
    return 0

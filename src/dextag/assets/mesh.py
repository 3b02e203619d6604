"""Mesh objects (OBJ/STL/PLY): validation, coacd convex decomposition and an SDF grid, cached by mesh hash.

`load_mesh_object(path)` returns an `ObjectSpec` with one `Part("grid")` whose `grid` is a cached `.npz`:
`values (X,Y,Z)` m (negative inside), `origin (3,)`, `spacing (3,)` (the format `dextag.tactile.sdf` reads),
plus the convex hulls (`hull_count`, `hull{i}_verts (V,3)`, `hull{i}_faces (F,3)`) that become the MuJoCo
collision geoms. Mesh units are metres; the object frame is the mesh frame shifted so that the bounding
box is centred in x/y and its bottom rests on the table at `rest_height`.

Cache: `$DEXTAG_CACHE` or `~/.cache/dextag/meshes`, file name = sha256(mesh bytes + settings).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dextag.assets.object_spec import ObjectSpec, Part
from dextag.errors import DextagError
from dextag.utils.atomic import atomic_path

MESH_EXTENSIONS = (".obj", ".stl", ".ply")


@dataclass(frozen=True)
class MeshConfig:
    """Decomposition and SDF settings (part of the cache key)."""

    density: float = 700.0  # kg/m^3, used when no mass is given
    coacd_threshold: float = 0.08  # concavity threshold (smaller = more hulls)
    max_hulls: int = 16
    sdf_resolution: int = 32  # voxels along the longest side
    sdf_margin: float = 0.01  # m of padding around the mesh


def cache_dir() -> Path:
    return Path(os.environ.get("DEXTAG_CACHE", Path.home() / ".cache" / "dextag")) / "meshes"


def validate_mesh(path) -> "trimesh.Trimesh":  # noqa: F821
    """Load and check a mesh file; raises `DextagError` (one line) for anything unusable."""
    import trimesh

    path = Path(path)
    if path.suffix.lower() not in MESH_EXTENSIONS:
        raise DextagError(f"{path}:extension: expected one of {', '.join(MESH_EXTENSIONS)}, found {path.suffix or 'none'!r}")
    if not path.is_file():
        raise DextagError(f"{path}: expected a mesh file, found no such file")
    if path.stat().st_size == 0:
        raise DextagError(f"{path}: expected a mesh, found an empty file")
    try:
        mesh = trimesh.load(path, force="mesh", process=True)
    except Exception as err:  # trimesh raises many types for malformed files
        raise DextagError(f"{path}: expected a readable {path.suffix[1:].upper()} mesh, found a parse error ({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DextagError(f"{path}: expected a mesh with faces, found none")
    if not mesh.is_watertight or not mesh.is_winding_consistent:
        from trimesh.grouping import group_rows

        open_edges = len(group_rows(mesh.edges_sorted, require_count=1))
        raise DextagError(f"{path}: expected a closed manifold mesh, found {open_edges} open edges"
                          + ("" if mesh.is_winding_consistent else " and inconsistent winding"))
    if mesh.volume <= 0:
        raise DextagError(f"{path}: expected a positive enclosed volume, found {mesh.volume:.3g} m^3 (inverted normals?)")
    return mesh


def _cache_key(data: bytes, cfg: MeshConfig) -> str:
    h = hashlib.sha256(data)
    h.update(repr(sorted(asdict(cfg).items())).encode())
    return h.hexdigest()[:24]


def _build_cache(mesh, cfg: MeshConfig, out: Path) -> None:
    import coacd
    import trimesh

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), threshold=cfg.coacd_threshold,
                            max_convex_hull=cfg.max_hulls, seed=0)
    lo, hi = mesh.bounds[0] - cfg.sdf_margin, mesh.bounds[1] + cfg.sdf_margin
    spacing = float((hi - lo).max() / (cfg.sdf_resolution - 1))
    shape = np.ceil((hi - lo) / spacing).astype(int) + 1
    axes = [lo[i] + spacing * np.arange(shape[i]) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = -trimesh.proximity.signed_distance(mesh, grid)  # trimesh: positive inside
    arrays = {
        "values": values.reshape(*shape).astype(np.float32),
        "origin": lo.astype(np.float32),
        "spacing": np.full(3, spacing, np.float32),
        "hull_count": np.array(len(parts)),
        "volume": np.array(mesh.volume),
        "bounds": mesh.bounds.astype(np.float64),
    }
    for i, (verts, faces) in enumerate(parts):
        arrays[f"hull{i}_verts"] = np.asarray(verts, np.float64)
        arrays[f"hull{i}_faces"] = np.asarray(faces, np.int32)
    with atomic_path(out, suffix=".npz") as tmp:
        np.savez_compressed(tmp, **arrays)


def hull_volume(verts: np.ndarray, faces: np.ndarray) -> float:
    """m^3 enclosed by a closed triangle mesh (divergence theorem; convex hulls from coacd)."""
    tri = verts[faces]
    return float(abs(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()) / 6.0)


def load_hulls(grid_path) -> list[tuple[np.ndarray, np.ndarray]]:
    """The convex hulls `[(verts (V,3) m, faces (F,3))]` stored with a mesh object's SDF grid."""
    with np.load(grid_path, allow_pickle=False) as z:
        return [(z[f"hull{i}_verts"], z[f"hull{i}_faces"]) for i in range(int(z["hull_count"]))]


def load_mesh_object(path, mass: float | None = None, friction=(1.0, 0.005, 0.0001), cfg: MeshConfig = MeshConfig(),
                     name: str | None = None) -> ObjectSpec:
    """An `ObjectSpec` for a mesh file: validated, decomposed (coacd) and voxelised once, then cached."""
    mesh = validate_mesh(path)
    centre = np.array([(mesh.bounds[0][0] + mesh.bounds[1][0]) / 2, (mesh.bounds[0][1] + mesh.bounds[1][1]) / 2, 0.0])
    mesh.apply_translation(-centre)
    key = _cache_key(Path(path).read_bytes(), cfg)
    out = cache_dir() / f"{key}.npz"
    if not out.exists():
        _build_cache(mesh, cfg, out)
    with np.load(out, allow_pickle=False) as z:
        bounds, volume = z["bounds"], float(z["volume"])
    half = (bounds[1] - bounds[0]) / 2
    return ObjectSpec(
        name=name or Path(path).stem,
        mass=mass if mass is not None else volume * cfg.density,
        parts=[Part("grid", tuple(float(h) for h in half), grid=str(out))],
        rest_height=float(-bounds[0][2]),
        friction=tuple(friction),
        extras={"mesh": str(path), "cache": str(out), "volume": volume},
    )

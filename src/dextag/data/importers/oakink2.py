"""OakInk2 importer: preview annotation pickles + program_info + object meshes -> `Demo`s (no tactile).

`dextag data import --format oakink2 --root OAKINK2 --out FILE.h5 [--categories cup,spoon,stick]
[--mano-model MANO_RIGHT.npz]` (routed here by `dextag.data.cli` as `import_main(argv)`).

What it reads (format: shared/reference/baselines.md §2): `anno_preview/<seq>.pkl` through the
restricted unpickler `dextag.data.safe_pickle` (numpy/builtins/torch tensors only; anything else is
refused, exit 2); `program/program_info/<seq>.json` for the primitives (one Demo per right-hand
primitive whose `obj_list_rh[0]` is of a requested category; the category comes from
`object_*/obj_desc.json` `obj_name`); `object_*/align_ds/<obj_id>/` (exactly one mesh).

Conversions, in order:
1. Hand keypoints from `raw_mano` with the user's MANO model (`dextag.data.importers.mano`; never
   downloaded; clear error without it). Synthetic fixtures carry precomputed keypoints instead
   (`dextag_synthetic_keypoints`, see `dextag.data.oakink2_fixtures`), used only without a model.
2. World: OakInk2 is y-up; p_z = `Y_UP_TO_Z_UP` @ p_y (= Rz(-90°) Rx(+90°), ManipTrans' transform),
   rotations likewise. Then a translation: z so that the manipulated object's lowest mesh point over
   the whole sequence is at the table top z = 0 (`place_on_table`), and x, y so that the object's
   position at the primitive's first frame is `origin_xy`.
3. Hand frames: `wrist_pos` = MANO wrist joint; `wrist_quat` = the palm frame built from the joints
   (+z wrist -> middle MCP, +y little MCP -> index MCP (thumb side), +x = y × z palmar), matching
   dextag's wrist convention (`dextag.data.demo`). `fingertip_pos` = tips in that frame;
   `fingertip_quat` = the distal joint's rotation relative to the hand root, in palm axes
   (identity with straight fingers).
4. Time: mocap frame ids at `OAKINK2_FPS` = 120 Hz, resampled to `fps` (default `DEMO_FPS`) by
   linear interpolation (positions) and slerp (rotations). Object-pose gaps up to `max_gap_frames`
   are interpolated and marked in `extras["object_interpolated"]`; a longer gap skips the primitive
   with a message (never silently filled).
5. `extras["fingertip_object_dist"] (T,5)` m: human fingertip to object surface (nearest of sampled
   surface points, as ManipTrans' chamfer distance) — the input of the ManipTrans contact weight.
"""

from __future__ import annotations

import ast
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import torch

from dextag.assets.objects import load_mesh_object
from dextag.constants import DEMO_FPS
from dextag.data import safe_pickle
from dextag.data.demo import Demo
from dextag.data.importers.mano import (MANO_DISTAL_JOINTS, forward_kinematics, global_rotations, load_mano_skeleton,
                                       palm_frame)
from dextag.data.store import write_dataset
from dextag.data.validate import short
from dextag.errors import DextagError
from dextag.utils.io_guard import check_output
from dextag.geometry import inverse_transform_points, mat_to_quat, quat_conj, quat_mul, quat_slerp, quat_to_mat

OAKINK2_FPS = 120.0
Y_UP_TO_Z_UP = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # Rz(-90°) @ Rx(+90°)
OBJECT_DIRS = ("object_preview", "object_raw", "object_repair")
MESH_SUFFIXES = (".obj", ".ply")
FIXTURE_MARKER = "SYNTHETIC_FIXTURE.txt"


@dataclass
class OakInk2Config:
    """Options of the OakInk2 import. Defaults: the paper's three categories at the control rate."""

    root: Path
    """OakInk2 root holding `anno_preview/`, `program/program_info/` and `object_preview/` (or object_raw)."""
    categories: tuple[str, ...] = ("cup", "spoon", "stick")
    """`obj_desc.json` names to import (right-hand primitives whose main object has that name)."""
    fps: float = DEMO_FPS
    """Output rate, Hz (the source is 120 Hz)."""
    mano_model: Path | None = None
    """The user's MANO right-hand model (`.npz`, or a `.pkl` of plain arrays). Never downloaded."""
    objects: Literal["mesh", "builtin"] = "mesh"
    """`mesh`: catalogue entry per object instance (its align_ds mesh, processed by dextag's mesh pipeline);
    `builtin`: name Demos by category and use dextag's procedural object of that name."""
    mesh_scale: float = 1.0
    """Multiply mesh vertices by this (OakInk2 meshes are in metres)."""
    place_on_table: bool = True
    """Shift z so the object's lowest point over the sequence is at z = 0."""
    origin_xy: tuple[float, float] = (0.0, 0.0)
    """World x, y (m) of the object at each primitive's first frame."""
    max_gap_frames: int = 12
    """Longest object-pose gap (source frames) that is interpolated; longer gaps skip the primitive."""
    limit: int | None = None
    """At most this many primitives per category (in file order)."""


def check_config(cfg: OakInk2Config) -> None:
    """Each option of the import, one line for the first bad one."""
    def fail(flag: str, expected: str, found) -> None:
        raise DextagError(f"--{flag}: expected {expected}, found {short(found)}")

    if not (isinstance(cfg.fps, (int, float)) and math.isfinite(cfg.fps) and 0 < cfg.fps <= 1000):
        fail("fps", "a rate in (0, 1000] Hz", cfg.fps)
    if not (math.isfinite(cfg.mesh_scale) and cfg.mesh_scale > 0):
        fail("mesh-scale", "a positive factor", cfg.mesh_scale)
    if not all(math.isfinite(v) for v in cfg.origin_xy):
        fail("origin-xy", "two finite numbers (m)", cfg.origin_xy)
    if cfg.max_gap_frames < 0:
        fail("max-gap-frames", "a frame count >= 0", cfg.max_gap_frames)
    if cfg.limit is not None and cfg.limit < 1:
        fail("limit", "at least 1 primitive per category", cfg.limit)
    if not cfg.categories:
        fail("categories", "at least one category", cfg.categories)


@dataclass(frozen=True)
class Primitive:
    """One right-hand primitive of a sequence: mocap frames [begin, end] on object `obj_id`."""

    seq: str
    index: int
    begin: int
    end: int
    obj_id: str
    category: str

    @property
    def demo_id(self) -> str:
        """ManipTrans' `20aed@0` index (5 hash characters @ primitive index), with `_` for `@` (store ids)."""
        m = re.search(r"seq__([0-9a-f]{5})", self.seq)
        return f"{m.group(1) if m else self.seq}_{self.index}"


@dataclass
class ImportReport:
    demos: list[Demo]
    catalogue: dict[str, dict]
    skipped: list[str] = field(default_factory=list)
    keypoint_source: str = "mano"


# --- files ------------------------------------------------------------------------------------------------

def _object_dir(root: Path) -> Path:
    for name in OBJECT_DIRS:
        if (root / name / "obj_desc.json").exists():
            return root / name
    raise DextagError(f"{root}: expected an OakInk2 root with {'|'.join(OBJECT_DIRS)}/obj_desc.json, found none")


def object_names(root: Path) -> dict[str, str]:
    """obj_id -> obj_name from `obj_desc.json`."""
    path = _object_dir(root) / "obj_desc.json"
    try:
        desc = json.loads(path.read_text())
        return {str(k): str(v["obj_name"]) for k, v in desc.items()}
    except (OSError, ValueError, TypeError, KeyError, AttributeError, RecursionError) as err:
        raise DextagError(f"{path}: expected {{obj_id: {{obj_id, obj_name}}}}, found unreadable content ({err!r:.80})") from None


def mesh_path(root: Path, obj_id: str) -> Path:
    """The single mesh of `align_ds/<obj_id>/`."""
    folder = _object_dir(root) / "align_ds" / obj_id
    meshes = sorted(p for p in folder.glob("*") if p.suffix.lower() in MESH_SUFFIXES) if folder.is_dir() else []
    if len(meshes) != 1:
        raise DextagError(f"{folder}: expected exactly one {'/'.join(MESH_SUFFIXES)} mesh, found {len(meshes)}")
    return meshes[0]


def _interval(value, where: str) -> tuple[int, int] | None:
    if value is None:
        return None
    if not (isinstance(value, (list, tuple)) and len(value) == 2 and all(isinstance(v, int) for v in value)):
        raise DextagError(f"{where}: expected an interval [begin, end] of mocap frame ids or None, found {value!r:.60}")
    return int(value[0]), int(value[1])


def list_primitives(root: Path, categories: tuple[str, ...]) -> list[Primitive]:
    """Right-hand primitives on objects of `categories`, ordered by sequence name then key order."""
    names = object_names(root)
    program_dir = root / "program" / "program_info"
    if not program_dir.is_dir():
        raise DextagError(f"{root}: expected program/program_info/<seq>.json files, found no such folder")
    found = []
    for path in sorted(program_dir.glob("*.json")):
        try:
            program = json.loads(path.read_text())
        except (OSError, ValueError, RecursionError) as err:
            raise DextagError(f"{path}: expected program_info JSON, found unreadable content ({err!r:.60})") from None
        for index, (key, info) in enumerate(program.items()):
            where = f"{path}:{key}"
            try:
                lh_rh = ast.literal_eval(key)  # "(lh_interval, rh_interval)", literals only
            except (ValueError, SyntaxError):
                raise DextagError(f"{where}: expected a key '(lh_interval, rh_interval)', found {key!r:.60}") from None
            if not (isinstance(lh_rh, tuple) and len(lh_rh) == 2):
                raise DextagError(f"{where}: expected a key '(lh_interval, rh_interval)', found {key!r:.60}")
            lh, rh = _interval(lh_rh[0], where), _interval(lh_rh[1], where)
            objs = info.get("obj_list_rh") if isinstance(info, dict) else None
            if rh is None or not objs:
                continue
            if lh is not None:  # ManipTrans: intersect when both hands are active
                rh = (max(lh[0], rh[0]), min(lh[1], rh[1]))
            obj_id = str(objs[0])
            category = names.get(obj_id)
            if category in categories and rh[1] > rh[0]:
                found.append(Primitive(path.stem, index, rh[0], rh[1], obj_id, category))
    return found


def read_annotation(path: Path) -> dict:
    """One `anno_preview` pickle, restricted-unpickled, with the keys the importer needs checked."""
    anno = safe_pickle.load(path)
    if not isinstance(anno, dict):
        raise DextagError(f"{path}: expected an annotation dict, found {type(anno).__name__}")
    for key, kind in (("mocap_frame_id_list", list), ("obj_transf", dict), ("raw_mano", dict)):
        if not isinstance(anno.get(key), kind):
            raise DextagError(f"{path}:{key}: expected a {kind.__name__}, found {type(anno.get(key)).__name__}")
    fids = anno["mocap_frame_id_list"]
    if not all(isinstance(f, (int, np.integer)) and not isinstance(f, bool) for f in fids):
        raise DextagError(f"{path}:mocap_frame_id_list: expected integer frame ids, found {short(fids)}")
    steps = np.diff(np.asarray(fids, np.int64))
    if (steps <= 0).any():
        k = int(np.argmax(steps <= 0))
        raise DextagError(f"{path}:mocap_frame_id_list: expected increasing frame ids, found {fids[k + 1]} "
                          f"after {fids[k]} at index {k + 1}")
    return anno


def _array(value, shape: tuple[int, ...], where: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64) if isinstance(value, (np.ndarray, list, tuple)) else None
    if arr is None or arr.size != int(np.prod(shape)):
        raise DextagError(f"{where}: expected an array of {int(np.prod(shape))} numbers {shape}, found "
                          f"{getattr(value, 'shape', type(value).__name__)}")
    arr = arr.reshape(shape)
    if not np.isfinite(arr).all():
        raise DextagError(f"{where}: expected finite numbers, found NaN/inf")
    return arr


# --- maths ------------------------------------------------------------------------------------------------

def resample(t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Linear interpolation of `values (F, …)` sampled at increasing `t_src (F,)` onto `t_dst (T,)`."""
    flat = values.reshape(len(t_src), -1)
    out = np.stack([np.interp(t_dst, t_src, flat[:, i]) for i in range(flat.shape[1])], axis=-1)
    return out.reshape((len(t_dst),) + values.shape[1:])


def resample_quat(t_src: np.ndarray, quats: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Slerp of unit quaternions `quats (F, …, 4)` wxyz at `t_src (F,)` onto `t_dst (T,)`."""
    i = np.clip(np.searchsorted(t_src, t_dst, side="right") - 1, 0, len(t_src) - 2)
    span = t_src[i + 1] - t_src[i]
    frac = np.clip((t_dst - t_src[i]) / span, 0.0, 1.0)
    q = torch.as_tensor(quats)
    frac_t = torch.as_tensor(frac).reshape((-1,) + (1,) * (q.dim() - 2)).expand(q[i].shape[:-1])
    return quat_slerp(q[i], q[i + 1], frac_t).numpy()


def _gaps(present: np.ndarray) -> list[int]:
    """Lengths of the runs of False in a bool array."""
    runs, n = [], 0
    for p in present:
        if p:
            if n:
                runs.append(n)
            n = 0
        else:
            n += 1
    return runs + ([n] if n else [])


# --- one primitive ----------------------------------------------------------------------------------------

def _hand_keypoints(anno: dict, fids: list[int], skeleton, where: str):
    """(F,16,3) joints, (F,16,4) local pose quats, (F,5,3) tips, all in the file's y-up world."""
    pose = np.stack([_array(anno["raw_mano"][f]["rh__pose_coeffs"], (16, 4), f"{where}:raw_mano/{f}/rh__pose_coeffs")
                     for f in fids])
    if skeleton is not None:
        tsl = np.stack([_array(anno["raw_mano"][f]["rh__tsl"], (3,), f"{where}:raw_mano/{f}/rh__tsl") for f in fids])
        joints, _, tips = forward_kinematics(torch.as_tensor(pose), torch.as_tensor(tsl), skeleton)
        return joints.numpy(), pose, tips.numpy()
    side = anno["dextag_synthetic_keypoints"]
    joints = np.stack([_array(side[f]["rh__joints"], (16, 3), f"{where}:dextag_synthetic_keypoints/{f}") for f in fids])
    tips = np.stack([_array(side[f]["rh__tips"], (5, 3), f"{where}:dextag_synthetic_keypoints/{f}") for f in fids])
    return joints, pose, tips


def primitive_to_demo(anno: dict, prim: Primitive, cfg: OakInk2Config, mesh_vertices: np.ndarray,
                      surface_points: np.ndarray, skeleton, where: str, object_name: str) -> Demo:
    """Cut, convert and resample one primitive. Raises `DextagError` with a reason if it cannot be used."""
    seq_fids = [int(f) for f in anno["mocap_frame_id_list"]]
    fids = [f for f in seq_fids if prim.begin <= f <= prim.end]
    transf = anno["obj_transf"].get(prim.obj_id)
    if not isinstance(transf, dict):
        raise DextagError(f"{where}:obj_transf: expected poses of {prim.obj_id}, found none")
    missing_mano = [f for f in fids if f not in anno["raw_mano"]]
    if missing_mano:
        raise DextagError(f"{where}:raw_mano: expected every primitive frame, {len(missing_mano)} missing")
    present = np.array([f in transf for f in fids])
    if not present.any():
        raise DextagError(f"{where}:obj_transf/{prim.obj_id}: expected poses in [{prim.begin}, {prim.end}], found none")
    first, last = np.flatnonzero(present)[[0, -1]]
    fids, present = fids[first:last + 1], present[first:last + 1]
    if max(_gaps(present), default=0) > cfg.max_gap_frames:
        raise DextagError(f"{where}:obj_transf/{prim.obj_id}: expected gaps of at most {cfg.max_gap_frames} frames, "
                          f"found {max(_gaps(present))}")
    if len(fids) < 2:
        raise DextagError(f"{where}: expected at least 2 frames, found {len(fids)}")
    C = torch.as_tensor(Y_UP_TO_Z_UP)
    t_src = (np.asarray(fids, dtype=np.float64) - fids[0]) / OAKINK2_FPS
    t_dst = np.arange(0.0, t_src[-1] + 1e-9, 1.0 / cfg.fps)

    # object: y-up 4x4 -> z-up pose; offset from the whole sequence (table) and the primitive start (xy)
    obj_fids = [f for f in fids if f in transf]
    T_obj = np.stack([_array(transf[f], (4, 4), f"{where}:obj_transf/{prim.obj_id}/{f}") for f in obj_fids])
    obj_R = C @ torch.as_tensor(T_obj[:, :3, :3])
    obj_p = T_obj[:, :3, 3] @ Y_UP_TO_Z_UP.T
    offset = np.zeros(3)
    if cfg.place_on_table:
        seq_T = np.stack([np.asarray(transf[f], np.float64).reshape(4, 4) for f in seq_fids if f in transf])
        lowest = ((mesh_vertices @ seq_T[:, :3, :3].transpose(0, 2, 1) + seq_T[:, None, :3, 3]) @ Y_UP_TO_Z_UP.T)[..., 2]
        offset[2] = -lowest.min()
    offset[:2] = np.asarray(cfg.origin_xy) - obj_p[0, :2]
    obj_p = obj_p + offset
    t_obj = (np.asarray(obj_fids, dtype=np.float64) - fids[0]) / OAKINK2_FPS
    object_pos = resample(t_obj, obj_p, t_dst)
    object_quat = resample_quat(t_obj, mat_to_quat(obj_R).numpy(), t_dst)

    # hand: keypoints (y-up) -> z-up -> palm frame, tips in it
    joints_y, pose, tips_y = _hand_keypoints(anno, fids, skeleton, where)
    joints = torch.as_tensor(joints_y @ Y_UP_TO_Z_UP.T + offset)
    tips = torch.as_tensor(tips_y @ Y_UP_TO_Z_UP.T + offset)
    rots = quat_mul(mat_to_quat(C).expand(len(fids), 16, 4), global_rotations(torch.as_tensor(pose)))
    palm = palm_frame(joints)
    root, distal = rots[:, 0], rots[:, list(MANO_DISTAL_JOINTS)]
    rel = quat_mul(distal, quat_conj(root)[:, None].expand(-1, 5, 4))
    tip_quat = quat_mul(quat_mul(quat_conj(palm)[:, None].expand(-1, 5, 4), rel), palm[:, None].expand(-1, 5, 4))
    R_palm = quat_to_mat(palm)
    tip_local = torch.einsum("tji,tfj->tfi", R_palm, tips - joints[:, None, 0])

    fingertip_world = resample(t_src, tips.numpy(), t_dst)
    dist = _surface_distance(fingertip_world, object_pos, object_quat, surface_points)
    return Demo(
        demo_id=prim.demo_id, object=object_name, fps=float(cfg.fps), t=t_dst,
        wrist_pos=resample(t_src, joints[:, 0].numpy(), t_dst), wrist_quat=resample_quat(t_src, palm.numpy(), t_dst),
        fingertip_pos=resample(t_src, tip_local.numpy(), t_dst),
        fingertip_quat=resample_quat(t_src, tip_quat.numpy(), t_dst),
        tactile_raw=None, tactile=None, object_pos=object_pos, object_quat=object_quat,
        source="oakink2",
        extras={"fingertip_object_dist": dist,
                "object_interpolated": resample(t_src, (~present).astype(np.float64), t_dst) > 0,
                "source_frame": fids[0] + t_dst * OAKINK2_FPS},
    )


def _surface_distance(tips: np.ndarray, obj_pos: np.ndarray, obj_quat: np.ndarray, surface: np.ndarray) -> np.ndarray:
    """(T,5) m: each world fingertip (T,5,3) to the nearest object surface sample (S,3 object frame)."""
    local = inverse_transform_points(torch.as_tensor(obj_pos), torch.as_tensor(obj_quat), torch.as_tensor(tips))
    return torch.cdist(local, torch.as_tensor(surface)[None].expand(len(tips), -1, -1)).amin(-1).numpy()


# --- the import -------------------------------------------------------------------------------------------

def _load_mesh(path: Path, scale: float):
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as err:
        raise DextagError(f"{path}: expected a triangle mesh, found an unreadable file ({type(err).__name__})") from None
    if not hasattr(mesh, "vertices") or len(mesh.vertices) < 4 or len(mesh.faces) == 0:
        raise DextagError(f"{path}: expected a triangle mesh, found {len(getattr(mesh, 'vertices', []))} vertices")
    mesh.apply_scale(scale)
    extent = float(np.max(mesh.extents))
    if extent > 1.0:
        raise DextagError(f"{path}: expected an object under 1 m (metres), found {extent:.3g} "
                          f"(millimetres? pass --mesh-scale 0.001)")
    return mesh


def import_oakink2(cfg: OakInk2Config, progress: bool = True) -> ImportReport:
    """Every matching primitive as a Demo, the catalogue for them, and the skipped primitives with reasons."""
    root = Path(cfg.root)
    if not root.is_dir():
        raise DextagError(f"{root}: expected an OakInk2 root folder, found no such folder")
    prims = list_primitives(root, tuple(cfg.categories))
    if cfg.limit is not None:
        prims = [p for c in cfg.categories for p in [q for q in prims if q.category == c][:cfg.limit]]
    if not prims:
        raise DextagError(f"{root}: expected right-hand primitives on {', '.join(cfg.categories)}, found none")
    fixture = (root / FIXTURE_MARKER).exists()
    skeletons = {}
    report = ImportReport(demos=[], catalogue={}, keypoint_source="mano" if cfg.mano_model else "fixture")
    meshes: dict[str, tuple] = {}
    from tqdm import tqdm

    anno_cache: tuple[str, dict] | None = None
    for prim in tqdm(prims, desc="oakink2", disable=not progress, file=sys.stderr):
        path = root / "anno_preview" / f"{prim.seq}.pkl"
        where = f"{path}"
        if anno_cache is None or anno_cache[0] != prim.seq:
            if not path.exists():
                report.skipped.append(f"{path}: expected the annotation of {prim.demo_id}, found no such file")
                continue
            anno_cache = (prim.seq, read_annotation(path))
        anno = anno_cache[1]
        skeleton = None
        if cfg.mano_model is not None:
            f0 = next(f for f in anno["mocap_frame_id_list"] if prim.begin <= f <= prim.end)
            betas = _array(anno["raw_mano"][f0]["rh__betas"], (10,), f"{where}:raw_mano/{f0}/rh__betas")
            key = (prim.seq, tuple(betas))
            skeleton = skeletons.get(key) or skeletons.setdefault(key, load_mano_skeleton(cfg.mano_model, betas))
        elif "dextag_synthetic_keypoints" not in anno:
            raise DextagError(f"{path}: expected a MANO model to compute hand keypoints (pass --mano-model "
                              "MANO_RIGHT.npz, obtained by you from mano.is.tue.mpg.de; dextag never downloads it), "
                              "found none")
        if prim.obj_id not in meshes:
            mpath = mesh_path(root, prim.obj_id)
            mesh = _load_mesh(mpath, cfg.mesh_scale)
            surface = np.asarray(mesh.sample(2048, seed=0), dtype=np.float64)
            meshes[prim.obj_id] = (mpath, np.asarray(mesh.convex_hull.vertices, np.float64), surface)
        mpath, hull, surface = meshes[prim.obj_id]
        name = prim.category if cfg.objects == "builtin" else f"{prim.category}-{prim.obj_id.replace('@', '-')}"
        try:
            demo = primitive_to_demo(anno, prim, cfg, hull, surface, skeleton, where, name)
        except DextagError as err:
            report.skipped.append(str(err))
            continue
        if fixture:
            demo.source = "oakink2-synthetic-fixture"
        report.demos.append(demo)
        if name not in report.catalogue:
            report.catalogue[name] = ({"kind": "builtin", "oakink2_obj_id": prim.obj_id} if cfg.objects == "builtin"
                                      else _mesh_entry(mpath, cfg.mesh_scale, prim))
    ids = [d.demo_id for d in report.demos]
    if len(set(ids)) != len(ids):
        for i, d in enumerate(report.demos):
            d.demo_id = f"{d.demo_id}#{i}"
    return report


def _mesh_entry(path: Path, scale: float, prim: Primitive) -> dict:
    """Catalogue entry for a mesh object; the mesh goes through dextag's mesh pipeline (hulls + SDF, cached)."""
    if scale != 1.0:
        raise DextagError(f"{path}: --objects mesh expects mesh files in metres (the mesh pipeline reads the file "
                          f"as is), found --mesh-scale {scale:g}; rescale the files or use --objects builtin")
    try:
        spec = load_mesh_object(str(path))
    except ImportError as err:
        raise DextagError(f"{path}: expected dextag's mesh pipeline (dextag.assets.mesh) for --objects mesh, found "
                          f"it unavailable ({err.name}); use --objects builtin") from None
    # NB: object poses refer to the mesh file's own frame (OakInk2 obj_transf)
    return {"kind": "mesh", "path": str(path.resolve()), "scale": scale, "category": prim.category,
            "oakink2_obj_id": prim.obj_id, "pose_frame": "mesh file", "mass": float(spec.mass),
            "n_parts": len(spec.parts)}


def import_main(argv: list[str]) -> int:
    """`dextag data import --format oakink2 …` (argv without `--format oakink2`)."""
    import tyro

    @dataclass
    class Args(OakInk2Config):
        out: Path = Path("oakink2.h5")
        """Output HDF5 dataset (written atomically)."""

    args = tyro.cli(Args, args=argv, prog="dextag data import --format oakink2")
    args.categories = tuple(c for item in args.categories for c in item.split(",") if c)  # cup,spoon or cup spoon
    check_output(args.out, [args.root, args.mano_model])
    check_config(args)
    report = import_oakink2(args)
    for line in report.skipped:
        print(f"skipped: {line}", file=sys.stderr)
    if not report.demos:  # a file of 0 demos would look like a successful import
        raise DextagError(f"{report.skipped[0] if report.skipped else args.root} (every one of the "
                          f"{len(report.skipped)} primitives was skipped; nothing written)")
    write_dataset(args.out, report.demos, catalogue=report.catalogue, source=args.root)
    counts = {c: sum(d.object.split("-")[0] == c for d in report.demos) for c in args.categories}
    print(f"{args.out}: {len(report.demos)} demos {counts} at {args.fps:g} Hz, keypoints from "
          f"{report.keypoint_source}, {len(report.skipped)} skipped")
    return 0

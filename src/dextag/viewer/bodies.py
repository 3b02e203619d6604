"""The scene's MuJoCo bodies as viser meshes: one frame node per body, its geoms (the collision shapes of the
MJCF, or the hulls a mesh object was decomposed into) as children; `pose(qpos)` moves every frame to a qpos."""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import trimesh

from dextag.assets.scene import build_scene


def geom_mesh(model: mujoco.MjModel, g: int) -> trimesh.Trimesh | None:
    """Geom g as a mesh in its body's frame (None: a plane or an unsupported type)."""
    t, size = model.geom_type[g], model.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    elif t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        mesh = trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=(12, 12))
    elif t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        mesh = trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=24)
    elif t == mujoco.mjtGeom.mjGEOM_BOX:
        mesh = trimesh.creation.box(extents=2 * size)
    elif t == mujoco.mjtGeom.mjGEOM_MESH:
        m = model.geom_dataid[g]
        v0, nv, f0, nf = model.mesh_vertadr[m], model.mesh_vertnum[m], model.mesh_faceadr[m], model.mesh_facenum[m]
        mesh = trimesh.Trimesh(model.mesh_vert[v0:v0 + nv].copy(), model.mesh_face[f0:f0 + nf].copy(), process=False)
    else:
        return None
    tf = np.eye(4)
    tf[:3, :3] = _matrix(model.geom_quat[g])
    tf[:3, 3] = model.geom_pos[g]
    return mesh.apply_transform(tf)


def _matrix(quat: np.ndarray) -> np.ndarray:
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, np.asarray(quat, dtype=np.float64))
    return out.reshape(3, 3)


@functools.lru_cache(maxsize=4)
def scene_model(object_name: str) -> mujoco.MjModel:
    """The compiled scene (table, xArm7 + WUJI, the object) that every view draws from."""
    return build_scene(object_name).compile()


def site_positions(model: mujoco.MjModel, qpos: np.ndarray, names) -> np.ndarray:
    """(T,K,3) world positions of the named sites along a qpos trajectory (T,34)."""
    data, ids = mujoco.MjData(model), [model.site(n).id for n in names]
    out = np.empty((len(qpos), len(ids), 3))
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out[t] = data.site_xpos[ids]
    return out


def _rgb(model: mujoco.MjModel, g: int) -> tuple[int, int, int]:
    return tuple(int(255 * c) for c in model.geom_rgba[g][:3])


def add_table(server, model: mujoco.MjModel) -> None:
    """The world's geoms (the table; the floor plane is left out), once."""
    for g in np.flatnonzero(model.geom_bodyid == 0):
        mesh = geom_mesh(model, g)
        if mesh is not None:
            server.scene.add_mesh_simple(f"/world/{model.geom(g).name or g}", mesh.vertices, mesh.faces,
                                         color=_rgb(model, g))


class SceneBodies:
    """The bodies of `model` as frames under `prefix` (e.g. /robot, /ghost); `robot=False` draws the object only."""

    def __init__(self, server, model: mujoco.MjModel, prefix: str, robot: bool = True, opacity: float | None = None):
        self.model, self.data = model, mujoco.MjData(model)
        self.frames = {}
        for b in range(1, model.nbody):
            name = model.body(b).name
            if not robot and name != "object":
                continue
            self.frames[b] = server.scene.add_frame(f"{prefix}/{name}", show_axes=False)
            for g in np.flatnonzero(model.geom_bodyid == b):
                mesh = geom_mesh(model, g)
                if mesh is not None:
                    server.scene.add_mesh_simple(f"{prefix}/{name}/geom{g}", mesh.vertices, mesh.faces,
                                                 color=_rgb(model, g), opacity=opacity)

    def pose(self, qpos: np.ndarray) -> None:
        """Move the body frames to the scene qpos (34: arm 7, hand 20, object pos + wxyz)."""
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        for b, frame in self.frames.items():
            frame.position = self.data.xpos[b].copy()
            frame.wxyz = self.data.xquat[b].copy()

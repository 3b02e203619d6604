"""Offscreen rendering of a scene (MUJOCO_GL=egl or osmesa on CPU): one RGB image per call."""

from __future__ import annotations

import mujoco
import numpy as np


def render_image(model: mujoco.MjModel, data: mujoco.MjData, camera: "str | mujoco.MjvCamera" = "overview", width: int = 960,
                 height: int = 720, points_world: np.ndarray | None = None, point_rgba: np.ndarray | None = None,
                 point_radius: float = 0.0012) -> np.ndarray:
    """(height, width, 3) uint8 image from `camera` (a model camera name or an `MjvCamera`); optional marker spheres at `points_world (P,3)` m."""
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        renderer.update_scene(data, camera=camera)
        if points_world is not None:
            scene = renderer.scene
            colors = np.broadcast_to(point_rgba if point_rgba is not None else (1, 0, 0, 1), (len(points_world), 4))
            for p, c in zip(points_world, colors):
                if scene.ngeom >= scene.maxgeom:
                    break
                mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE,
                                    np.array([point_radius, 0, 0]), np.asarray(p, float), np.eye(3).ravel(),
                                    np.asarray(c, np.float32))
                scene.ngeom += 1
        return renderer.render().copy()


def tactile_points_world(model: mujoco.MjModel, data: mujoco.MjData, points) -> np.ndarray:
    """(P,3) m world positions of `TactilePoints` on the hand as posed in `data` (after `mj_kinematics`)."""
    out = np.empty_like(points.pos)
    for name in points.body_names:
        sel = points.body == name
        b = model.body(name).id
        out[sel] = data.xpos[b] + points.pos[sel] @ data.xmat[b].reshape(3, 3).T
    return out


def render_scene(object: str = "pen", points: bool = False, camera: str = "overview", width: int = 960,
                 height: int = 720, pose: str = "home") -> np.ndarray:
    """Image of the scene (optionally with the tactile points, coloured by pixel).

    `camera`: a model camera (`overview`, `closeup`) or `palm` (a free camera facing the palm).
    `pose`: `home` (the keyframe) or `grasp` (the end of the object's scripted grasp, `assets.grasp`).
    """
    from dextag.assets.scene import compile_scene

    model = compile_scene(object)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    if pose == "grasp":
        from dextag.assets.grasp import SCRIPTS, run_grasp

        if object not in SCRIPTS:
            from dextag.errors import DextagError

            raise DextagError(f"--pose grasp: expected an object with a scripted grasp ({', '.join(SCRIPTS)}), found {object!r}")
        data.qpos[:] = run_grasp(model, SCRIPTS[object]).key_qpos[-1]
    mujoco.mj_kinematics(model, data)
    world = rgba = None
    if points:
        from dextag.tactile.points import tactile_points
        from dextag.tactile.points_plot import pixel_colors

        pts = tactile_points()
        world = tactile_points_world(model, data, pts)
        rgba = np.concatenate([pixel_colors(pts.pixel), np.ones((len(pts), 1))], axis=1)
    cam = palm_camera(model, data) if camera == "palm" else camera
    return render_image(model, data, camera=cam, width=width, height=height, points_world=world, point_rgba=rgba)


def palm_camera(model: mujoco.MjModel, data: mujoco.MjData, distance: float = 0.33) -> mujoco.MjvCamera:
    """A free camera on the palmar side of the hand, looking at the palm and fingers."""
    import math

    from dextag.assets.wuji_constants import PALM_BODY

    b = model.body(PALM_BODY).id
    rot = data.xmat[b].reshape(3, 3)
    normal = rot[:, 0]
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = data.xpos[b] + rot @ np.array([0.0, 0.0, 0.09])
    cam.distance = distance
    cam.azimuth = math.degrees(math.atan2(-normal[1], -normal[0])) + 20.0
    cam.elevation = -20.0
    return cam

"""Offscreen rendering of a scene (MUJOCO_GL=egl or osmesa on CPU): one RGB image per call."""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np

from dextag.assets.grasp import SCRIPTS, run_grasp
from dextag.assets.scene import compile_scene
from dextag.assets.wuji_constants import PALM_BODY
from dextag.errors import DextagError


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


def render_scene(object: str = "pen", camera: str = "overview", width: int = 960, height: int = 720,
                 pose: str = "home", overlay: Callable | None = None) -> np.ndarray:
    """Image of the scene, optionally with marker spheres: `overlay(model, data) -> (points_world (P,3) m, rgba
    (P,4))` on the posed scene (the tactile points coloured by pixel: `tactile.points_plot.points_overlay`).

    `camera`: a model camera (`overview`, `closeup`) or `palm` (a free camera facing the palm).
    `pose`: `home` (the keyframe) or `grasp` (the end of the object's scripted grasp, `assets.grasp`).
    """
    model = compile_scene(object)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    if pose == "grasp":
        if object not in SCRIPTS:
            raise DextagError(f"--pose grasp: expected an object with a scripted grasp ({', '.join(SCRIPTS)}), found {object!r}")
        data.qpos[:] = run_grasp(model, SCRIPTS[object]).key_qpos[-1]
    mujoco.mj_kinematics(model, data)
    world, rgba = overlay(model, data) if overlay is not None else (None, None)
    cam = palm_camera(model, data) if camera == "palm" else camera
    return render_image(model, data, camera=cam, width=width, height=height, points_world=world, point_rgba=rgba)


def palm_camera(model: mujoco.MjModel, data: mujoco.MjData, distance: float = 0.33) -> mujoco.MjvCamera:
    """A free camera on the palmar side of the hand, looking at the palm and fingers."""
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

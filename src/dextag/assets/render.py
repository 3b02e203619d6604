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

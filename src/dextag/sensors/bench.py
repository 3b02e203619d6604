"""`dextag bench camera`: point clouds per second, ray casting (`mujoco.batch` `Batch.ray`) vs depth
rendering (`mujoco.Renderer`, one world at a time), on the pen scene with the wrist camera, from the
`home` keyframe with random arm/hand perturbations. Prints JSON and appends a row to BENCHMARKS.md."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np
import tyro

from dextag.assets.scene import build_scene
from dextag.sensors.camera import WristCamera, WristCameraConfig, add_wrist_camera, to_point_cloud
from dextag.utils.bench import record


@dataclass
class Args:
    envs: int = 64  # worlds per capture
    repeats: int = 5
    width: int = WristCameraConfig.width  # rays per row (the camera default)
    height: int = WristCameraConfig.height
    nthread: int = 0  # Batch threads (0 = all cores)
    seed: int = 0
    torch_threads: int = 1  # the cloud post-processing is tiny; 2 threads thrash on a shared 2-core box
    no_append: bool = False  # print only, do not append to BENCHMARKS.md


def main(argv: list[str]) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco
    from mujoco import batch as mjb

    args = tyro.cli(Args, args=argv)
    import torch

    torch.set_num_threads(args.torch_threads)
    cfg = WristCameraConfig(width=args.width, height=args.height)
    spec = build_scene("pen")
    add_wrist_camera(spec, cfg)
    model = spec.compile()
    cam = WristCamera(model, cfg)
    rng = np.random.default_rng(args.seed)
    batch = mjb.Batch(model, args.envs, nthread=args.nthread or os.cpu_count() or 1)
    qpos, xpos, xquat = batch.bind("qpos"), batch.bind("xpos"), batch.bind("xquat")
    batch.reset(keyframe=0)
    qpos[:, :27] += rng.normal(0, 0.1, (args.envs, 27))
    batch.forward()

    def ray_clouds():
        dist, dirs, origin = cam.cast_batch(batch, xpos[:, cam.body_id], xquat[:, cam.body_id])
        return to_point_cloud(dist, dirs, origin, cfg)

    ray_clouds()  # warm-up (first torch calls)
    t0 = time.perf_counter()
    for _ in range(args.repeats):
        ray_clouds()
    ray_s = (time.perf_counter() - t0) / args.repeats

    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, args.height, args.width)
    q_all = np.array(qpos)

    def render_clouds():
        out = []
        for i in range(args.envs):
            data.qpos[:] = q_all[i]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            out.append(cam.depth_distances(renderer, data))
        origin, dirs = cam.rays(np.array(xpos[:, cam.body_id]), np.array(xquat[:, cam.body_id]))
        return to_point_cloud(np.concatenate(out), dirs, origin, cfg)

    render_clouds()  # warm-up (GL context)
    t0 = time.perf_counter()
    for _ in range(args.repeats):
        render_clouds()
    render_s = (time.perf_counter() - t0) / args.repeats
    renderer.close()
    record("camera", {"envs": args.envs, "rays": args.width * args.height, "n_points": cfg.n_points,
                      "raycast_clouds_per_s": round(args.envs / ray_s, 1),
                      "depth_render_clouds_per_s": round(args.envs / render_s, 1),
                      "raycast_speedup": round(render_s / ray_s, 2), "backend": "cpu", "gl": os.environ["MUJOCO_GL"],
                      "load_avg_1min": round(os.getloadavg()[0], 2)},
           append=not args.no_append)
    return 0

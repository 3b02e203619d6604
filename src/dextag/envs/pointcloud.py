"""`PointCloudEnv`: a `TrackingEnv` whose observations also hold the wrist-camera point cloud.

Group `student_points` (N, P, 3): the ray-cast wrist camera (`sensors.camera`) in each world's current
state, world frame minus the current wrist position. The distillation student's third input.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from dextag.errors import DextagError
from dextag.sensors.camera import WristCamera, WristCameraConfig, to_point_cloud

POINTS_GROUP = "student_points"


class PointCloudEnv:
    """Wraps a `TrackingEnv` on the CPU backend: adds group `student_points` (N,P,3) to its observations.

    Points: ray-cast wrist camera (`sensors.camera`) in each world's current state, world frame minus the
    wrist position. Everything else (step semantics, extras, completion bookkeeping) is the env's.
    """

    def __init__(self, env, camera: WristCameraConfig = WristCameraConfig(), seed: int = 0):
        self.env, self.camera_cfg = env, camera
        batch = getattr(env.backend, "batch", None)
        if batch is None:
            raise DextagError("distill:backend: expected the CPU backend (mujoco.batch ray casting), found "
                              f"{type(env.backend).__name__}")
        self.camera = WristCamera(env.backend.sim.model, camera)
        self.generator = torch.Generator().manual_seed(seed)
        self.num_envs, self.num_actions, self.device = env.num_envs, env.num_actions, env.device

    def __getattr__(self, name):  # episode_length_buf, completion_log, reference_completion, cfg, ...
        return getattr(self.env, name)

    def _with_points(self, obs: TensorDict) -> TensorDict:
        s = self.env.state
        dist, dirs, origin = self.camera.cast_batch(self.env.backend.batch, s.wrist_pos.double().numpy(),
                                                    s.wrist_quat.double().numpy())
        pc = to_point_cloud(dist, dirs, origin, self.camera_cfg, self.generator)
        obs[POINTS_GROUP] = pc.points - s.wrist_pos[:, None, :].to(pc.points)
        return obs

    def get_observations(self) -> TensorDict:
        return self._with_points(self.env.get_observations())

    def step(self, actions: torch.Tensor):
        obs, rew, done, extras = self.env.step(actions)
        return self._with_points(obs), rew, done, extras

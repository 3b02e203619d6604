"""The deploy runtime sees what the student saw in training: `SimRobot` + `StudentObsBuilder` against the
student-mode `TrackingEnv`, same start, same actions."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def test_sim_robot_and_obs_builder_match_the_student_env(tmp_path):
    sys.path.insert(0, str(Path(__file__).parents[1] / "rl"))
    from real_refs import write_recorded_refs

    from dextag.data.store import open_dataset
    from dextag.deploy.obs import StudentObsBuilder
    from dextag.deploy.run import sim_scene
    from dextag.deploy.sim_robot import SimRobot
    from dextag.envs.reference import ReferenceSet
    from dextag.envs.config import TrackingEnvConfig
    from dextag.envs.tracking import TrackingEnv

    path = tmp_path / "refs.h5"
    write_recorded_refs(path, n_refs=1, length=24)
    ref = open_dataset(path).load("rec0")
    env = TrackingEnv(TrackingEnvConfig(num_envs=1, student=True, mode="eval", action_mode="absolute",
                                        print_spec=False), ReferenceSet.from_file(path))
    robot = SimRobot(sim_scene("pen"))
    robot.reset(ref.object_pos[0], ref.object_quat[0], qpos=np.concatenate([ref.arm_qpos[0], ref.hand_qpos[0]]))
    builder = StudentObsBuilder(ref.object_pos, ref.object_quat, env.ctrl_low.numpy(), env.ctrl_high.numpy())
    obs, state = env.get_observations(), robot.read()
    builder.reset(state)
    for k in range(20):
        deployed = builder.build(k, state, None)
        for group in ("student", "student_future"):  # joints, wrist pose, last action, history; object targets
            np.testing.assert_allclose(deployed[group][0], obs[group][0].numpy(), atol=2e-4, rtol=0, err_msg=f"{group}@{k}")
        np.testing.assert_allclose(robot.object_pose()[0], env.backend.state().object_pos[0].numpy(), atol=1e-5)
        action = env.ctrl_to_action(env._targets(env.refs.frame(env.ref_idx, env.t + 1))["joint_pos"])
        obs, _, _, _ = env.step(action)
        robot.send(builder.action_to_target(action[0].numpy()))
        builder.record(state, action[0].numpy())
        state = robot.read()

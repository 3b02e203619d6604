"""Open-loop replay: a reference recorded from the simulator itself replays to full completion."""

import math

import torch

from dextag.envs.reference import ReferenceSet
from dextag.eval.replay import replay
from dextag.geometry import inverse_transform_points


def recorded_reference(pen_scene, length=25):
    """Drive the scene with a smooth hand-closing command and record the states as a reference."""
    from dextag.sim.backend import make_backend

    be = make_backend("cpu", pen_scene.sim_model, 1, 4, object_parts=pen_scene.obj.parts, nthread=1)
    s = be.state()
    q0 = s.qpos[:, :27].clone()
    rows = {k: [] for k in ("joint_pos", "wrist_pos", "wrist_quat", "tips", "object_pos", "object_quat")}

    def add(state, q):
        rows["joint_pos"].append(q[0])
        rows["wrist_pos"].append(state.wrist_pos[0])
        rows["wrist_quat"].append(state.wrist_quat[0])
        rows["tips"].append(inverse_transform_points(state.wrist_pos, state.wrist_quat, state.fingertip_pos)[0])
        rows["object_pos"].append(state.object_pos[0])
        rows["object_quat"].append(state.object_quat[0])

    add(s, q0)
    for k in range(1, length):
        q = q0.clone()
        q[:, 7:] += 0.3 * math.sin(math.pi * k / length)  # hand joints flex and return
        q[:, 1] += 0.05 * k / length  # shoulder moves a little
        be.step(q)
        add(be.state(), q)
    st = {k: torch.stack(v)[None] for k, v in rows.items()}
    return ReferenceSet(ids=["recorded"], object="pen", lengths=torch.tensor([length]), joint_pos=st["joint_pos"],
                        wrist_pos=st["wrist_pos"], wrist_quat=st["wrist_quat"], fingertip_local=st["tips"],
                        object_pos=st["object_pos"], object_quat=st["object_quat"],
                        tactile=torch.zeros(1, length, 768), has_tactile=torch.tensor([False]))


def test_replay_of_a_recorded_reference_completes(pen_scene, make_env):
    refs = recorded_reference(pen_scene)
    env = make_env(refs, num_envs=1, mode="eval")
    out = replay(env)
    assert out["completion"] == {"recorded": 1.0}
    assert out["mean_completion"] == 1.0
    assert sum(out["termination"].values()) == 0
    # the open-loop replay reproduces the recorded motion: tracking rewards near 1 (the recorded poses);
    # hand joints are compared with the commanded targets, which the PD servos follow with a lag
    for term in ("wrist_pos", "fingertip_pos", "object_pos", "object_rot"):
        assert out["reward"][term] > 0.99, (term, out["reward"])
    assert out["reward"]["hand_joints"] > 0.8


def test_replay_reports_terminations(pen_scene, make_env):
    refs = recorded_reference(pen_scene)
    refs.wrist_pos[0, 10:, 2] += 0.2  # the reference wrist leaves: fingertips mismatch from frame 10
    env = make_env(refs, num_envs=2, mode="eval")
    out = replay(env)
    assert out["termination"]["fingertip"] == 1
    assert out["completion"]["recorded"] == 9 / 24

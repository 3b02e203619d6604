"""`deploy.start.demo_relative_start`: the palm starts where a reference's palm started, relative to the object."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from dextag.errors import DextagError


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    import sys

    sys.path.insert(0, str(Path(__file__).parents[1] / "rl"))
    from real_refs import write_recorded_refs

    from dextag.data.store import open_dataset
    from dextag.deploy.run import sim_scene

    path = tmp_path_factory.mktemp("start") / "refs.h5"
    write_recorded_refs(path, n_refs=1, length=4)
    return sim_scene("pen"), path, open_dataset(path).load("rec0")


def _relative(model, q, obj_pos, obj_quat):
    from dextag.deploy.start import palm_pose
    from dextag.geometry import quat_apply, quat_conj, quat_mul

    pos, quat = palm_pose(model, q[:7], q[7:])
    inv = quat_conj(torch.as_tensor(np.asarray(obj_quat, np.float64)))
    rel_pos = quat_apply(inv, torch.as_tensor(pos - np.asarray(obj_pos)))
    return rel_pos.numpy(), quat_mul(inv, torch.as_tensor(quat))


def test_the_palm_keeps_the_demos_pose_relative_to_a_moved_object(setup):
    from dextag.deploy.start import demo_relative_start
    from dextag.geometry import quat_angle, quat_mul

    model, path, ref = setup
    q_ref = np.concatenate([ref.arm_qpos[0], ref.hand_qpos[0]])
    # the object where the demo had it: the demo's own joints
    same, demo_id = demo_relative_start(model, ref.object_pos[0], ref.object_quat[0], path)
    assert demo_id == "rec0"
    np.testing.assert_allclose(same, q_ref, atol=1e-3)
    named, _ = demo_relative_start(model, ref.object_pos[0], ref.object_quat[0], path, "rec0")  # --start-id
    np.testing.assert_array_equal(named, same)
    with pytest.raises(DextagError, match="expected a demo id"):
        demo_relative_start(model, ref.object_pos[0], ref.object_quat[0], path, "nope")
    # turned 0.3 rad about z and moved 3 cm / -2 cm: the palm turns and moves with it (hand joints unchanged)
    yaw = np.array([math.cos(0.15), 0.0, 0.0, math.sin(0.15)])
    c, s = math.cos(0.3), math.sin(0.3)
    pos = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ ref.object_pos[0] + [0.03, -0.02, 0.0]
    quat = quat_mul(torch.as_tensor(yaw), torch.as_tensor(ref.object_quat[0])).numpy()
    moved, _ = demo_relative_start(model, pos, quat, path)
    np.testing.assert_array_equal(moved[7:], ref.hand_qpos[0])
    want_pos, want_quat = _relative(model, q_ref, ref.object_pos[0], ref.object_quat[0])
    got_pos, got_quat = _relative(model, moved, pos, quat)
    np.testing.assert_allclose(got_pos, want_pos, atol=2e-3)
    assert float(quat_angle(got_quat, want_quat)) < 0.01


def test_an_unreachable_start_is_refused(setup):
    from dextag.deploy.start import demo_relative_start

    model, path, ref = setup
    with pytest.raises(DextagError, match="IK error"):
        demo_relative_start(model, ref.object_pos[0] + [3.0, 0.0, 0.0], ref.object_quat[0], path)

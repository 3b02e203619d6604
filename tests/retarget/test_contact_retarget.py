"""Contact-aware retargeting: grasp-centred scaling, the squeeze of touching fingertips, targets above the table."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import torch

from dextag.envs.reference import robot_wrist_pos
from dextag.retarget.reference import above_table, grasp_pivot, robot_wrist, squeeze_targets


def _tips() -> np.ndarray:
    tips = np.zeros((2, 5, 3))
    tips[:, :, 0] = np.arange(5) * 0.01  # finger f at x = f cm
    tips[1, :, 2] = 0.1
    return tips


def test_grasp_pivot_is_the_mean_of_touching_tips():
    gates = np.zeros((2, 5), bool)
    gates[0, [0, 1]] = True  # (0,0,0), (0.01,0,0)
    gates[1, 2] = True  # (0.02,0,0.1)
    np.testing.assert_allclose(grasp_pivot(_tips(), gates), [0.01, 0.0, 0.1 / 3])


def test_grasp_pivot_without_contact_or_with_missing_tips():
    np.testing.assert_allclose(grasp_pivot(_tips(), np.zeros((2, 5), bool)), [0.02, 0.0, 0.05])
    tips = _tips()
    tips[1] = np.nan  # a lost frame does not count
    np.testing.assert_allclose(grasp_pivot(tips, None), [0.02, 0.0, 0.0])


def test_robot_wrist_keeps_the_pivot_in_place():
    # identity: shift = (1 - 0.8) * (0.1, 0, 0.2) = (0.02, 0, 0.04)
    w = robot_wrist(np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]), np.array([0.1, 0.0, 0.2]), 0.8)
    np.testing.assert_allclose(w, [[0.02, 0.0, 0.04]], atol=1e-12)
    # 90 deg about z: the wrist-frame shift (0.02, 0, 0.04) is (0, 0.02, 0.04) in the world
    q = np.array([[math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]])
    w = robot_wrist(np.array([[1.0, 2.0, 3.0]]), q, np.array([0.1, 0.0, 0.2]), 0.8)
    np.testing.assert_allclose(w, [[1.0, 2.02, 3.04]], atol=1e-12)


def test_squeeze_moves_touching_tips_toward_each_other():
    tips = torch.zeros(3, 5, 3, dtype=torch.float64)
    tips[:, 1, 0] = 0.04  # index 4 cm from the thumb along x
    gates = torch.zeros(3, 5, dtype=torch.bool)
    gates[:, [0, 1]] = True
    gates[2, 1] = False  # frame 2: one finger alone, nothing to press against
    out = squeeze_targets(tips, gates, depth=0.01, window=1)
    np.testing.assert_allclose(out[:2, 0, 0], [0.01, 0.01])  # thumb toward the index
    np.testing.assert_allclose(out[:2, 1, 0], [0.03, 0.03])  # index toward the thumb
    torch.testing.assert_close(out[2], tips[2])
    torch.testing.assert_close(out[:, 2:], tips[:, 2:])  # fingers off the object stay where they are


def test_squeeze_ramps_with_the_window():
    tips = torch.zeros(5, 5, 3, dtype=torch.float64)
    tips[:, 1, 0] = 0.04
    gates = torch.zeros(5, 5, dtype=torch.bool)
    gates[2:, [0, 1]] = True  # contact starts at frame 2
    out = squeeze_targets(tips, gates, depth=0.01, window=3)
    # the gate averaged over 3 frames at frame 2 is 2/3 (frames 1..3 = 0, 1, 1)
    np.testing.assert_allclose(float(out[2, 0, 0]), 0.01 * 2 / 3)


def test_above_table_raises_only_tips_below_the_limit():
    wrist = np.array([[0.0, 0.0, 0.05]])
    quat = np.array([[1.0, 0.0, 0.0, 0.0]])
    targets = torch.tensor([[[0.0, 0.0, -0.06], [0.01, 0.0, -0.02]] + [[0.0, 0.0, 0.0]] * 3], dtype=torch.float64)
    out = above_table(targets, wrist, quat, 0.003)
    np.testing.assert_allclose(out[0, 0], [0.0, 0.0, -0.047])  # world z -0.01 -> 0.003
    torch.testing.assert_close(out[0, 1:], targets[0, 1:])


def test_reference_uses_the_retargeted_palm_position():
    human = np.zeros((4, 3))
    demo = SimpleNamespace(wrist_pos=human, extras={})
    assert robot_wrist_pos(demo) is human
    demo.extras["retarget_wrist_pos"] = human + 0.01
    np.testing.assert_allclose(robot_wrist_pos(demo), human + 0.01)


def test_a_negative_squeeze_backs_touching_tips_off_and_starts_use_the_unsqueezed_hand():
    tips = torch.zeros(1, 5, 3, dtype=torch.float64)
    tips[:, 1, 0] = 0.04
    gates = torch.zeros(1, 5, dtype=torch.bool)
    gates[:, [0, 1]] = True
    out = squeeze_targets(tips, gates, depth=-0.005, window=1)
    np.testing.assert_allclose(out[0, :2, 0].numpy(), [-0.005, 0.045])  # 5 mm apart from the centre, each
    from dextag.envs.reference import start_hand_qpos

    demo = SimpleNamespace(hand_qpos=np.zeros((3, 20)), extras={})
    assert start_hand_qpos(demo) is demo.hand_qpos
    demo.extras["retarget_start_hand_qpos"] = np.ones((3, 20))
    np.testing.assert_allclose(start_hand_qpos(demo), 1.0)


def test_retarget_stores_an_unsqueezed_start_posture_for_touching_frames(monkeypatch):
    from dextag.retarget import reference
    from dextag.retarget.reference import RetargetConfig, default_chains, retarget_demo

    hand, arm = default_chains()
    q_mid = hand.mid()[None].double()
    tips = hand.fk(q_mid).tip_pos[0].numpy()  # wrist-frame robot tips at mid range: reachable, touching
    T = 12
    demo = SimpleNamespace(fingertip_pos=np.tile(tips, (T, 1, 1)), wrist_pos=np.tile([0.1, 0.0, 0.25], (T, 1)),
                           wrist_quat=np.tile([0.0, 1.0, 0.0, 0.0], (T, 1)), tactile=None,
                           extras={}, demo_id="d", fps=50.0)
    monkeypatch.setattr(reference, "demo_gates", lambda d: np.ones((T, 5), bool))  # the glove: every tip touches
    cfg = RetargetConfig(scale_fingertips=False, grasp_centred=False, min_tip_height=None)
    r = retarget_demo(demo, hand, arm, cfg)
    assert r.start_hand_qpos is not None and "retarget_start_hand_qpos" in r.extras()
    squeezed = hand.fk(torch.as_tensor(r.hand_qpos)).tip_pos.numpy()
    start = hand.fk(torch.as_tensor(r.start_hand_qpos)).tip_pos.numpy()
    # the start posture's tips sit on the (unsqueezed) targets; the servo targets are pulled inward
    assert np.linalg.norm(start - tips, axis=-1)[T // 2].mean() < 0.004
    assert np.linalg.norm(squeezed - tips, axis=-1)[T // 2].mean() > np.linalg.norm(start - tips, axis=-1)[T // 2].mean() + 0.003


def test_geometric_contact_gates_by_hand():
    """A 10 mm sphere at (1, 0, 0), the wrist at the origin turned 90 deg about z: tips in the wrist frame at
    (0, -0.995, 0) -> world (0.995, 0, 0), 5 mm outside the surface (15 mm from the centre): on; at
    (0, -0.97, 0) -> world (0.97, 0, 0), 20 mm outside: off at 20 mm (strict), on at 21 mm; a NaN tip reads off."""
    from dextag.assets.object_spec import Part
    from dextag.retarget.reference import geometric_contact_gates

    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    tips = np.zeros((1, 5, 3))
    tips[0, 0] = (0.0, -0.995, 0.0)
    tips[0, 1] = (0.0, -0.97, 0.0)
    tips[0, 2] = (0.0, -1.0, 0.0)  # at the centre: inside
    tips[0, 3] = (0.0, 0.0, 0.0)  # 1 m away
    tips[0, 4] = np.nan
    args = (tips, np.zeros((1, 3)), np.array([[c, 0.0, 0.0, s]]), np.array([[1.0, 0.0, 0.0]]),
            np.array([[1.0, 0.0, 0.0, 0.0]]), [Part("sphere", (0.01,))])
    assert geometric_contact_gates(*args, distance=0.02).tolist() == [[True, False, True, False, False]]
    assert geometric_contact_gates(*args, distance=0.021).tolist() == [[True, True, True, False, False]]


def test_contact_gates_source_is_a_config_field():
    from dextag.errors import DextagError
    from dextag.retarget.reference import RetargetConfig, contact_gates

    demo = SimpleNamespace(tactile=None)
    assert contact_gates(demo, RetargetConfig(gate_source="glove")) is None
    import pytest

    with pytest.raises(DextagError, match="gate-source"):
        contact_gates(demo, RetargetConfig(gate_source="magic"))

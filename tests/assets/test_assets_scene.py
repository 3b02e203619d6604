"""Scene layout contract (docs/architecture.md, dextag.assets) and resting physics."""

import mujoco
import numpy as np
import pytest

from dextag.assets import sensors
from dextag.assets import wuji_constants as W
from dextag.assets import xarm7_constants as X
from dextag.assets.objects import OBJECTS, get_object
from dextag.assets.scene import build_scene


@pytest.mark.parametrize("name", OBJECTS)
def test_scene_layout(name):
    m = build_scene(name).compile()
    assert (m.nq, m.nv, m.nu) == (34, 33, 27)
    assert m.opt.timestep == 0.005 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert [m.actuator(i).name for i in range(7)] == list(X.ARM_ACTUATORS)
    assert [m.actuator(i).name for i in range(7, 27)] == list(W.HAND_ACTUATORS)
    assert [m.joint(i).name for i in range(28)] == list(X.ARM_JOINTS) + list(W.HAND_JOINTS) + ["object_free"]
    assert m.jnt_qposadr[m.joint("object_free").id] == 27
    table = m.geom("table")
    assert abs(table.pos[2] + table.size[2]) < 1e-12  # top face at z = 0
    spec = get_object(name)
    assert abs(m.body_subtreemass[m.body("object").id] - spec.mass) < 1e-9
    for s in W.FINGERTIP_SITES:
        m.site(s)


@pytest.mark.parametrize("name", ["pen", "hammer", "cup"])
def test_home_rests(name):
    """From `home` the object stays put, the table carries its weight and nothing touches the arm."""
    m = build_scene(name).compile()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    start = d.qpos[27:30].copy()
    for _ in range(200):
        mujoco.mj_step(m, d)
    assert np.abs(d.qpos[27:30] - start).max() < 1e-3
    out = sensors.read_contacts(m, d.sensordata)
    weight = get_object(name).mass * 9.81
    assert abs(out["table_force"][0] - weight) < 0.02 * weight
    assert out["arm_contact_force"][0] == 0
    assert not out["object_contact"].any()
    palm = d.body(W.PALM_BODY).xpos
    assert palm[2] > 0.25 and abs(palm[0]) < 0.1  # hand above the table in front of the robot


def test_fingertip_distance_sensors_match_geom_distance():
    m = build_scene("pen").compile()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    out = sensors.read_contacts(m, d.sensordata)
    obj = m.geom("object_part0").id
    for i in range(5):
        tip = m.geom(f"right_finger{i + 1}_tip_geom").id
        expected = mujoco.mj_geomDistance(m, d, tip, obj, sensors.DIST_CUTOFF, None)
        assert 0 < out["fingertip_dist"][0, i] == pytest.approx(expected, abs=1e-9)


def test_arm_contact_and_object_contact_sensors():
    """A hammer dropped on the forearm shows up in arm_contact_force; the table then carries nothing."""
    m = build_scene("hammer").compile()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_kinematics(m, d)
    link4 = m.body("link4").id
    above = d.xpos[link4] + d.xmat[link4].reshape(3, 3) @ np.array([0.0775, -0.15, 0.0]) + [0, 0, 0.08]
    d.qpos[27:30] = above
    for _ in range(60):
        mujoco.mj_step(m, d)
    out = sensors.read_contacts(m, d.sensordata)
    assert out["arm_contact_force"][0] > 0.5
    assert out["table_force"][0] == 0.0
    assert out["hand_object_penetration"][0] == 0.0


def test_no_adjacent_link_contacts():
    """Across random hand poses no contact joins a body to its parent (or link2 to the palm)."""
    m = build_scene("pen").compile()
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    lo, hi = m.jnt_range[7:27].T
    palm = m.body(W.PALM_BODY).id
    seen = 0
    for _ in range(50):
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        d.qpos[7:27] = rng.uniform(lo, hi)
        mujoco.mj_forward(m, d)
        for c in d.contact[:d.ncon]:
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if 0 in (b1, b2):  # the table is on the world body
                continue
            assert m.body_parentid[b1] != b2 and m.body_parentid[b2] != b1
            names = {m.body(b1).name, m.body(b2).name}
            assert not (palm in (b1, b2) and any(n.endswith("link2") for n in names))
            seen += 1
    assert seen > 0  # the poses do produce (non-adjacent) self-contacts


def test_object_inertia_pen_matches_cylinder():
    from dextag.assets.scene import object_inertia

    props = object_inertia("pen")
    m, r, half = 0.015, 0.007, 0.07
    axial, transverse = m * r**2 / 2, m * (3 * r**2 + (2 * half) ** 2) / 12
    np.testing.assert_allclose(sorted(props["inertia"]), sorted([axial, transverse, transverse]), rtol=1e-6)
    np.testing.assert_allclose(props["com"], 0, atol=1e-12)
    hammer = object_inertia("hammer")
    assert abs(hammer["com"][0] - 0.35 * 0.125 / 0.45) < 1e-6  # the head pulls the centre of mass to x = 9.7 cm

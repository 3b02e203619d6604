"""The tactile sensor on the real WUJI hand points: a pen pressed into the index fingertip pad.

Acceptance (issue 5): pressed 2 mm into the pad (2 mm past the skin = the sample points) -> ~4 N on the
points in contact, only index-finger pixels lit; 1 mm apart -> 0. And a static-scene check against MuJoCo's
own contact detection and touch sensor on the same hand and pen: same bodies in contact, the same depth
(points sit `skin_offset` = 0.5 mm outside the collision capsule), touch > 0 exactly when we read force.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

pytest.importorskip("dextag.tactile.points")
pytest.importorskip("dextag.assets.wuji_hand")

from dextag.assets import collision  # noqa: E402
from dextag.assets.objects import get_object  # noqa: E402
from dextag.assets.wuji_hand import build_hand  # noqa: E402
from dextag.glove.layout import load_layout  # noqa: E402
from dextag.geometry import mat_to_quat  # noqa: E402
from dextag.tactile import fingertip_gates  # noqa: E402
from dextag.tactile.points import PointsConfig, tactile_points  # noqa: E402
from dextag.tactile.sensor import TactileSensor  # noqa: E402

INDEX_BODY = "right_finger2_link4"


@pytest.fixture(scope="module")
def rig():
    """The hand (palm fixed at the origin, joints at 0 clipped to range), a mocap pen, a touch site on the index tip."""
    spec = build_hand()
    pen = get_object("pen")
    body = spec.worldbody.add_body(name="pen", mocap=True)
    for k, part in enumerate(pen.parts):
        g = body.add_geom(name=f"pen{k}", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=(*part.size, 0),
                          pos=part.pos, quat=part.quat)
        collision.set_group(g, "object")
    link4 = next(b for b in spec.bodies if b.name == INDEX_BODY)
    link4.add_site(name="index_touch", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(0.025, 0, 0), pos=(0, 0, 0.015))
    spec.add_sensor(name="index_touch", type=mujoco.mjtSensor.mjSENS_TOUCH, objtype=mujoco.mjtObj.mjOBJ_SITE,
                    objname="index_touch")
    m = spec.compile()
    d = mujoco.MjData(m)
    for j in range(m.njnt):  # joints at 0, clipped into their range
        d.qpos[m.jnt_qposadr[j]] = np.clip(0.0, *m.jnt_range[j])
    mujoco.mj_forward(m, d)
    points = tactile_points()
    sensor = TactileSensor(points, pen, body_names=points.body_names)
    return m, d, pen, points, sensor


def _pen_pose(m, d, pen, points, gap: float):
    """World pose of the pen whose surface is `gap` m outside the outermost index pad point (negative = pressed)."""
    sel = (points.body == INDEX_BODY) & (points.region == "f2_distal")
    n_body = points.normal[sel].mean(axis=0)
    n_body /= np.linalg.norm(n_body)
    p_star = points.pos[sel][np.argmax(points.pos[sel] @ n_body)]
    b = m.body(INDEX_BODY).id
    rot = d.xmat[b].reshape(3, 3)
    n_w = rot @ n_body
    p_w = d.xpos[b] + rot @ p_star
    axis_w = np.cross(n_w, rot[:, 2])  # across the finger
    axis_w /= np.linalg.norm(axis_w)
    radius = pen.parts[0].size[0]
    center = p_w + n_w * (radius + gap)
    # object frame: the pen's part axis (object x) -> axis_w, object z -> n_w
    frame = np.stack([axis_w, np.cross(n_w, axis_w), n_w], axis=1)
    quat = mat_to_quat(torch.as_tensor(frame)).numpy()
    return center, quat


def _read(m, d, pen, points, sensor, gap):
    center, quat = _pen_pose(m, d, pen, points, gap)
    d.mocap_pos[0], d.mocap_quat[0] = center, quat
    mujoco.mj_forward(m, d)
    ids = [m.body(n).id for n in sensor.body_names]
    data = sensor.update(torch.tensor(d.xpos[ids][None], dtype=torch.float32),
                         torch.tensor(d.xquat[ids][None], dtype=torch.float32),
                         torch.tensor(center[None], dtype=torch.float32), torch.tensor(quat[None], dtype=torch.float32))
    return data


def _pen_contacts(m, d):
    pen_body = m.body("pen").id
    out = []
    for c in d.contact[: d.ncon]:
        b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
        if pen_body in (b1, b2):
            out.append((m.body(int(b2 if b1 == pen_body else b1)).name, float(c.dist)))
    return out


def test_pen_2mm_into_index_pad_gives_4N_on_index_pixels_only(rig):
    m, d, pen, points, sensor = rig
    data = _read(m, d, pen, points, sensor, gap=-0.002)
    force = data.force[0].numpy()
    touching = force > 0
    assert touching.sum() >= 3
    assert force.max() == pytest.approx(4.0, rel=0.01)  # 2000 N/m x 2 mm at the deepest point
    assert set(points.body[touching]) <= {"right_finger2_link3", INDEX_BODY}
    layout = load_layout()
    index_pixels = layout.regions["f2_distal"] | layout.regions["f2_middle"] | layout.regions["f2_proximal"]
    lit = data.map[0].numpy() > 0
    assert lit.any() and not (lit & ~index_pixels).any()
    assert (lit & layout.regions["f2_distal"]).any()
    assert fingertip_gates(data.map, layout).tolist() == [[False, True, False, False, False]]


def test_pen_1mm_apart_gives_zero(rig):
    m, d, pen, points, sensor = rig
    data = _read(m, d, pen, points, sensor, gap=+0.001)
    assert data.force.abs().max().item() == 0.0 and data.map.abs().max().item() == 0.0


@pytest.mark.parametrize("gap", [-0.002, -0.001, 0.001])
def test_static_scene_agrees_with_mujoco_contacts_and_touch(rig, gap):
    m, d, pen, points, sensor = rig
    data = _read(m, d, pen, points, sensor, gap=gap)
    contacts = _pen_contacts(m, d)
    touch = float(d.sensor("index_touch").data[0])
    force = data.force[0].numpy()
    ours = set(points.body[force > 0])
    skin = PointsConfig().skin_offset
    if gap > -skin:  # the pen does not reach the collision capsule
        assert contacts == [] and touch == 0.0
    else:
        mujoco_bodies = {name for name, dist in contacts if dist < 0}
        assert mujoco_bodies == ours
        mj_depth = -min(dist for _, dist in contacts)
        our_depth = force.max() / sensor.stiffness
        # same geometry, points 0.5 mm outside the capsule; MuJoCo finds the deepest point of the continuous
        # surface, we the deepest sample point (~4.5 mm apart on a 7.5 mm radius: sagitta <= ~0.35 mm)
        assert -5e-5 <= mj_depth - (our_depth - skin) <= 4e-4
        assert touch > 0.0
    if gap > 0:
        assert not ours

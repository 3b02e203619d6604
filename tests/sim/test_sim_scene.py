"""The CPU backend on the real scene (assets.scene): contract shapes, tactile bodies, fingertip distances."""

from __future__ import annotations

import mujoco
import pytest
import torch

pytest.importorskip("dextag.assets.scene")

from dextag.assets.objects import get_object  # noqa: E402
from dextag.assets.scene import build_scene  # noqa: E402
from dextag.sim import make_backend  # noqa: E402
from dextag.sim.model import prepare_model  # noqa: E402


@pytest.fixture(scope="module")
def scene():
    obj = get_object("pen")
    return prepare_model(build_scene(obj)), obj


def test_real_scene_backend_contract(scene):
    sim, obj = scene
    bk = make_backend("cpu", sim, 3, object_parts=obj.parts, nthread=2)
    assert sim.fingertip_dist_adr is not None  # the scene's distance sensors are used
    s = bk.state()
    assert s.qpos.shape == (3, 34) and s.hand_body_pos.shape == (3, len(bk.hand_body_names), 3)
    from dextag.tactile.points import tactile_points

    assert set(tactile_points().body_names) <= set(bk.hand_body_names)
    bk.step(s.qpos[:, :27])
    s = bk.state()
    assert not s.bad.any()
    # fingertip_dist = MuJoCo's own distal-capsule-to-pen distance at the same state
    m = sim.model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = s.qpos[1].double(), s.qvel[1].double()
    mujoco.mj_forward(m, d)
    pen_geom = m.body("object").geomadr[0]
    for i in range(5):
        g = m.geom(f"right_finger{i + 1}_tip_geom").id
        expected = mujoco.mj_geomDistance(m, d, g, pen_geom, 0.2, None)
        assert s.fingertip_dist[1, i].item() == pytest.approx(expected, abs=2e-5)


def test_pen_between_fingers_reads_contact(scene):
    """Put the pen at the index fingertip: its distance goes to ~0 or below, the others stay positive."""
    sim, obj = scene
    bk = make_backend("cpu", sim, 1, substeps=1, object_parts=obj.parts, nthread=1)
    s = bk.state().clone()
    tip = s.fingertip_pos[0, 1]
    s.qpos[0, 27:30] = tip + torch.tensor([0.0, 0.0, -0.012])
    bk.reset(torch.ones(1, dtype=torch.bool), s)
    d = bk.state().fingertip_dist[0]
    assert d[1] < 0.005 and (d[[0, 2, 3, 4]] > d[1]).all()


def test_filtered_scene_resets_the_command_filters():
    """With `SceneConfig.filtered()` (27 act states) a reset to a state holds it: act = ctrl = the pose, on
    the CPU backend and (if installed) the Warp backend, and both then step alike."""
    from dextag.assets.scene import SceneConfig

    obj = get_object("pen")
    sim = prepare_model(build_scene(obj, SceneConfig().filtered()))
    assert sim.model.na == 27
    backends = [make_backend("cpu", sim, 2, object_parts=obj.parts, nthread=2)]
    try:
        import mujoco_warp  # noqa: F401

        backends.append(make_backend("warp", sim, 2, object_parts=obj.parts, device="cpu"))
    except ImportError:
        pass
    start = backends[0].state().clone()
    start.qpos[:, 1] += 0.05  # shoulder moved: the reset must not pull it back to the home targets
    start.qpos[:, 7:27] += 0.1
    ones = torch.ones(2, dtype=torch.bool)
    for bk in backends:
        bk.reset(ones, start)
        act = bk._act.cpu() if isinstance(bk._act, torch.Tensor) else torch.as_tensor(bk._act)
        torch.testing.assert_close(act.float(), start.qpos[:, :27].float(), atol=1e-6, rtol=0)
        for _ in range(5):
            bk.step(start.qpos[:, :27])
    states = [bk.state() for bk in backends]
    # unsynced filters (act = 0) would swing the arm towards q = 0; the weak hand servos sag a little under gravity
    torch.testing.assert_close(states[0].qpos[:, :7], start.qpos[:, :7], atol=5e-3, rtol=0)
    torch.testing.assert_close(states[0].qpos[:, 7:27], start.qpos[:, 7:27], atol=3e-2, rtol=0)
    for s in states[1:]:
        torch.testing.assert_close(s.qpos.cpu(), states[0].qpos, atol=1e-3, rtol=0)

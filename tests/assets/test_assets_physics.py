"""Physical plausibility: random PD targets on many worlds (mujoco.batch), scripted grasps."""

import mujoco
import numpy as np
import pytest
from mujoco import batch as mjb

from dextag.assets import sensors
from dextag.assets.ik import palm_ik
from dextag.assets.scene import SceneConfig, compile_scene, sync_act

PALM_DOWN = (0.5, 0.5, 0.5, -0.5)  # wxyz: palm normal (+x) -> world -z, palm +y -> world +x, fingers -> world -y


def random_pd_rollout(obj: str, n_worlds: int, seconds: float, seed: int = 0, arm_amplitude: float = 0.1,
                      hold: float = 0.5, ramp: bool = True, cfg: SceneConfig = SceneConfig()) -> dict:
    """Hand above `obj`; every `hold` s a new random target: hand uniform over the full ctrl range, arm within
    +-`arm_amplitude` rad of the start pose. `ramp`: the targets move linearly to the new draw over the
    period (a policy's smooth targets); otherwise they jump. `cfg`: the scene config. Returns the max hand-object penetration per
    world (m), whether each world touched the object, and whether the state stayed finite."""
    m = compile_scene(obj, cfg)
    q_arm, err = palm_ik(m, (0.0, 0.12, 0.08), PALM_DOWN)
    assert err < 1e-4
    b = mjb.Batch(m, nsim=n_worlds, nthread=2)
    qpos, ctrl, sd = b.bind("qpos"), b.bind("ctrl"), b.bind("sensordata")
    act = b.bind("act") if m.na else None
    b.reset(keyframe=m.key("home").id)
    qpos[:, :7], ctrl[:, :7] = q_arm, q_arm
    if act is not None:  # the command filters start at the targets
        sync_act(m, ctrl, act)
    b.forward()
    rng = np.random.default_rng(seed)
    lo, hi = m.actuator_ctrlrange[7:].T
    every = int(round(hold / m.opt.timestep))
    found = sensors.sensor_slices(m)[sensors.HAND_OBJECT_MINDIST_SENSOR].start
    penetration = np.zeros(n_worlds)
    touched = np.zeros(n_worlds, bool)
    start = np.array(ctrl)
    for step in range(int(round(seconds / m.opt.timestep))):
        if step % every == 0:
            start = np.array(ctrl)
            goal = np.concatenate([q_arm + rng.uniform(-arm_amplitude, arm_amplitude, (n_worlds, 7)),
                                   rng.uniform(lo, hi, (n_worlds, 20))], axis=1)
        s = (step % every + 1) / every if ramp else 1.0
        ctrl[:] = start + (goal - start) * s
        b.step()
        penetration = np.maximum(penetration, sensors.hand_object_penetration(m, sd))
        touched |= sd[:, found] > 0
    return {"penetration": penetration, "touched": touched, "finite": bool(np.isfinite(qpos).all())}


def test_random_pd_short():
    out = random_pd_rollout("hammer", n_worlds=8, seconds=2.0)
    assert out["finite"]
    assert out["touched"].sum() >= 2  # the fingers do reach the object
    assert out["penetration"].max() < 0.005


_JUMP_DEFAULT = pytest.mark.xfail(reason="default servo (no command filter): jumping targets reach 5-7 mm "
                                  "(results/assets_random_pd_jump.txt)", strict=False)


@pytest.mark.slow
@pytest.mark.parametrize("model,ramp", [("default", True), ("filtered", True), ("filtered", False),
                                        pytest.param("default", False, marks=_JUMP_DEFAULT)],
                         ids=["default-ramp", "filtered-ramp", "filtered-jump", "default-jump"])
@pytest.mark.parametrize("obj", ["pen", "hammer"])
def test_random_pd_64_worlds_10s(obj, model, ramp):
    """Issue 3: 64 worlds x 10 s of random targets, re-drawn every 0.5 s and approached linearly (ramp) or
    jumping: finite, < 5 mm hand-object penetration. Jumping targets need the 0.1 s command filter
    (`SceneConfig.filtered()`, see `assets.wuji_hand`); numbers in results/assets_random_pd_jump.txt."""
    cfg = SceneConfig().filtered() if model == "filtered" else SceneConfig()
    out = random_pd_rollout(obj, n_worlds=64, seconds=10.0, ramp=ramp, cfg=cfg)
    assert out["finite"]
    assert out["touched"].mean() > 0.5
    assert out["penetration"].max() < 0.005, f"max {out['penetration'].max() * 1000:.1f} mm"


@pytest.mark.parametrize("model", ["default", "filtered"])
@pytest.mark.parametrize("obj", ["pen", "hammer"])
def test_scripted_grasp_lifts_and_holds(obj, model):
    """The scripted grasp lifts the object >= 10 cm clear of the table and holds it 2 s without slipping
    (also with the 0.1 s command filters of `SceneConfig.filtered()`)."""
    from dextag.assets.grasp import SCRIPTS, run_grasp

    m = compile_scene(obj, SceneConfig().filtered() if model == "filtered" else SceneConfig())
    result = run_grasp(m, SCRIPTS[obj], hold=2.0)
    assert result.ik_error < 1e-4
    hold = result.hold()
    assert hold.sum() == 400
    lift = result.object_pos[hold, 2] - result.rest_pos[2]
    assert lift.min() > 0.10, f"origin lift {lift.min():.3f} m"
    last = result.t > result.t[-1] - 1.0
    drift = np.linalg.norm(result.object_pos[last][-1] - result.object_pos[last][0])
    assert drift < 0.005, f"object moved {drift * 1000:.1f} mm in the last second of the hold"
    d = mujoco.MjData(m)
    d.qpos[:] = result.key_qpos[-1]
    mujoco.mj_forward(m, d)
    table = m.geom("table").id
    clearance = min(mujoco.mj_geomDistance(m, d, g, table, 1.0, None)
                    for g in range(m.ngeom) if m.geom_bodyid[g] == m.body("object").id)
    assert clearance > 0.10, f"lowest point {clearance:.3f} m above the table"
    mujoco.mj_step(m, d)  # sensors of the held pose
    contact = dict(zip(sensors.CONTACT_BODIES, sensors.read_contacts(m, d.sensordata)["object_contact"][0]))
    assert contact["right_finger1_link4"] and contact["right_finger2_link4"]  # thumb and index pads hold it
    assert sensors.read_contacts(m, d.sensordata)["table_force"][0] == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("obj,kwargs", [("pen", dict(radius=0.007, dz=0.003)),
                                        ("hammer", dict(radius=0.015, along=0.09, dz=-0.004, ring=True))])
def test_synthesized_pinch_lifts(obj, kwargs):
    """Re-deriving the contact pose with `grasp_synth` gives a grasp that lifts as well."""
    import dataclasses

    from dextag.assets.grasp import SCRIPTS, palm_pose_of, run_grasp
    from dextag.assets.grasp_synth import synthesize_pinch

    m = compile_scene(obj)
    contact, cost = synthesize_pinch(m, restarts=2, **kwargs)
    assert cost < 0.01
    script = dataclasses.replace(SCRIPTS[obj], contact=contact, palm_pose=palm_pose_of(m, contact))
    result = run_grasp(m, script)
    assert (result.object_pos[result.hold(), 2] - result.rest_pos[2]).min() > 0.10

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from fakes import FakeClock, FakeCloud, FakeRobot, FakeWujiHand, FakeXArmAPI  # noqa: E402

from dextag.deploy.hardware import ArmHandRobot, WujiHand, XArm7
from dextag.deploy.loop import ControlLoop, LoopConfig
from dextag.deploy.metrics import (StageConfig, furthest_stage, format_stage_table, stage_table, tracked_fraction,
                                   writing_error)
from dextag.deploy.obs import StudentObsBuilder
from dextag.deploy.robot import JOINT_NAMES, N_JOINTS, RobotState, SensorLost, check_state
from dextag.deploy.safety import SafetyLimits, UnsafeCommand, clamp_command

LIMITS = SafetyLimits(lower=-np.ones(N_JOINTS), upper=np.ones(N_JOINTS), max_velocity=np.full(N_JOINTS, 2.0))


def test_joint_order_is_arm_then_hand():
    assert len(JOINT_NAMES) == 27 and JOINT_NAMES[0] == "joint1" and JOINT_NAMES[7] == "right_finger1_joint1"


def test_clamp_command_limits_position_then_velocity():
    last = np.zeros(N_JOINTS)
    target = np.zeros(N_JOINTS)
    target[0], target[1], target[2] = 5.0, 0.01, -0.5
    out = clamp_command(target, last, LIMITS, dt=0.02)  # max step 2 rad/s * 0.02 s = 0.04 rad
    assert out[0] == pytest.approx(0.04) and out[1] == pytest.approx(0.01) and out[2] == pytest.approx(-0.04)
    lim = SafetyLimits(LIMITS.lower, LIMITS.upper, np.full(N_JOINTS, 1e3), margin=0.1)
    assert clamp_command(np.full(N_JOINTS, 5.0), last, lim, 0.02)[0] == pytest.approx(0.9)
    bad = target.copy()
    bad[4] = np.nan
    with pytest.raises(UnsafeCommand):
        clamp_command(bad, last, LIMITS, 0.02)
    with pytest.raises(UnsafeCommand):
        clamp_command(np.zeros(5), last, LIMITS, 0.02)


def test_default_limits_come_from_the_robot_constants():
    lim = SafetyLimits.default(velocity_scale=0.5, margin=0.0)
    assert lim.lower[1] == pytest.approx(-2.059) and lim.upper[3] == pytest.approx(3.927)  # xArm joint2, joint4
    assert lim.max_velocity[0] == pytest.approx(0.5 * 3.14)
    assert lim.lower[7] == pytest.approx(0.0475)  # thumb joint1


def test_check_state_rejects_nan_wrong_shape_and_stale_readings():
    ok = RobotState(np.zeros(N_JOINTS), np.zeros(N_JOINTS), stamp=1.0)
    check_state(ok, now=1.05, max_age=0.1)
    with pytest.raises(SensorLost, match="old"):
        check_state(ok, now=1.5, max_age=0.1)
    with pytest.raises(SensorLost, match="not finite"):
        check_state(RobotState(np.full(N_JOINTS, np.nan), np.zeros(N_JOINTS), 1.0), 1.0, 0.1)
    with pytest.raises(SensorLost, match="shape"):
        check_state(RobotState(np.zeros(7), np.zeros(N_JOINTS), 1.0), 1.0, 0.1)


class ZeroObs:
    """Minimal obs builder: actions are joint targets directly (identity map)."""

    def reset(self, state):
        self.resets = getattr(self, "resets", 0) + 1

    def build(self, step, state, cloud):
        return {"q": state.qpos}

    def action_to_target(self, a):
        return a

    def record(self, state, a):
        pass


def test_loop_runs_at_a_fixed_rate_and_clamps_every_command():
    clock = FakeClock()
    robot = FakeRobot(clock, compute_time=0.004)
    loop = ControlLoop(robot, lambda obs: np.full(N_JOINTS, 0.5), ZeroObs(), LIMITS, LoopConfig(rate_hz=50.0),
                       cloud=FakeCloud(clock), clock=clock, sleep=clock.sleep)
    report = loop.run(10)
    assert report.steps == 10 and report.stopped is None and report.overruns == 0
    # each period: 4 ms of work (one read), then sleep to the 20 ms deadline
    assert clock.sleeps[1:] == pytest.approx([0.016] * 9)
    # velocity clamp: 2 rad/s * 20 ms = 0.04 rad per step towards 0.5
    np.testing.assert_allclose([c[0] for c in robot.sent], np.minimum(0.04 * np.arange(1, 11), 0.5))


def test_loop_counts_overruns_when_work_exceeds_the_period():
    clock = FakeClock()
    robot = FakeRobot(clock, compute_time=0.03)
    report = ControlLoop(robot, lambda o: np.zeros(N_JOINTS), ZeroObs(), LIMITS, LoopConfig(rate_hz=50.0),
                         clock=clock, sleep=clock.sleep).run(5)
    assert report.steps == 5 and report.overruns >= 4 and report.max_lateness > 0


def test_loop_stops_and_holds_on_sensor_loss_without_sending_more():
    clock = FakeClock()
    robot = FakeRobot(clock, fail_at=4)  # read 1 is the initial check, reads 2-3 are steps 0-1
    report = ControlLoop(robot, lambda o: np.zeros(N_JOINTS), ZeroObs(), LIMITS, clock=clock, sleep=clock.sleep).run(10)
    assert report.stopped.startswith("SensorLost") and report.steps == 2 and len(robot.sent) == 2
    assert robot.holds == 1
    clock = FakeClock()
    robot = FakeRobot(clock)
    report = ControlLoop(robot, lambda o: np.zeros(N_JOINTS), ZeroObs(), LIMITS, cloud=FakeCloud(clock, lost_after=3),
                         clock=clock, sleep=clock.sleep).run(10)
    assert "point cloud" in report.stopped and len(robot.sent) == 3 and robot.holds == 1


def test_loop_holds_then_reraises_a_policy_exception():
    clock = FakeClock()
    robot = FakeRobot(clock)

    def broken(obs):
        raise RuntimeError("inference failed")

    with pytest.raises(RuntimeError, match="inference failed"):
        ControlLoop(robot, broken, ZeroObs(), LIMITS, clock=clock, sleep=clock.sleep).run(3)
    assert robot.holds == 1 and robot.sent == []


def test_xarm_adapter_streams_radians_in_servo_mode():
    drv = FakeXArmAPI(q=np.arange(7) * 0.1)
    arm = XArm7(driver=drv)
    arm.connect()
    assert drv.calls[:3] == [("motion_enable", True), ("set_mode", 1), ("set_state", 0)]
    q, qd, _ = arm.read()
    np.testing.assert_allclose(q, np.arange(7) * 0.1)
    arm.send(np.full(7, 0.2))
    assert drv.calls[-1] == ("set_servo_angle_j", [0.2] * 7, True)
    arm.hold()
    assert drv.calls[-1] == ("set_state", 4)
    bad = XArm7(driver=FakeXArmAPI(code=3))
    bad.connect()
    with pytest.raises(SensorLost, match="code 3"):
        bad.read()


def test_wuji_adapter_writes_5x4_targets_and_differentiates_velocity():
    t = iter([0.0, 0.1])
    hand = WujiHand(driver=FakeWujiHand(), clock=lambda: next(t))
    hand.connect()
    hand.read()
    hand.driver.q[:] = 0.05
    q, qd, _ = hand.read()
    np.testing.assert_allclose(qd, 0.5)
    hand.send(np.arange(20) * 0.01)
    np.testing.assert_allclose(hand.driver.calls[-1][1], (np.arange(20) * 0.01).reshape(5, 4))


def test_dry_run_never_imports_the_sdks(monkeypatch):
    import importlib

    def no_import(name, *a, **k):
        raise AssertionError(f"imported {name}")

    monkeypatch.setattr(importlib, "import_module", no_import)
    robot = ArmHandRobot(XArm7(dry_run=True), WujiHand(dry_run=True), q_init=np.full(N_JOINTS, 0.1))
    robot.connect()
    np.testing.assert_allclose(robot.read().qpos, 0.1)
    robot.send(np.full(N_JOINTS, 0.2))
    np.testing.assert_allclose(robot.read().qpos, 0.2)
    assert len(robot.arm.sent) == 1 and len(robot.hand.sent) == 1


def test_missing_sdk_is_a_one_line_error():
    from dextag.errors import DextagError

    with pytest.raises(DextagError, match="xarm-python-sdk"):
        XArm7(dry_run=False).connect()


def test_arm_hand_robot_never_half_sends():
    arm, hand = XArm7(driver=FakeXArmAPI()), WujiHand(driver=FakeWujiHand())
    robot = ArmHandRobot(arm, hand)
    robot.connect()
    with pytest.raises(ValueError):
        robot.send(np.full(N_JOINTS - 1, 0.1))  # wrong shape: nothing reaches either part
    q = np.full(N_JOINTS, 0.1)
    q[20] = np.inf
    with pytest.raises(ValueError):
        robot.send(q)
    assert arm.sent == [] and hand.sent == []
    # the hand link fails after the arm part went out: both are told to hold, later sends refuse
    robot.hand.driver.fail_write = True
    with pytest.raises(IOError):
        robot.send(np.full(N_JOINTS, 0.1))
    assert arm.driver.calls[-1] == ("set_state", 4)
    robot.hand.driver.fail_write = False
    with pytest.raises(RuntimeError, match="nothing sent"):
        robot.send(np.full(N_JOINTS, 0.1))
    assert len(arm.sent) == 1


def _line(T, z):
    pos = np.zeros((T, 3))
    pos[:, 2] = z
    return pos


def test_furthest_stage_hand_cases():
    T, quat = 10, np.tile([1.0, 0, 0, 0], (10, 1))
    ref = _line(T, 0.01)
    ref[3:8, 2] = 0.1  # lifted between frames 3 and 7, functional from frame 5
    cfg = StageConfig(lift_height=0.03, pos_limit=0.05, place_tol=0.02)
    assert furthest_stage(_line(T, 0.01), quat, ref, quat, 5, cfg) == 0  # never lifted
    obj = ref.copy()
    assert furthest_stage(obj, quat, ref, quat, 5, cfg) == 3  # perfect tracking
    dropped = ref.copy()
    dropped[8:, :2] = 0.2  # lands 20 cm away
    assert furthest_stage(dropped, quat, ref, quat, 5, cfg) == 2
    wrong = ref.copy()
    wrong[4:, 2] = 0.04 + 0.1  # lifted but 4 cm... then off by 10 cm at frame 5
    wrong[4:, 0] = 0.1
    assert furthest_stage(wrong, quat, ref, quat, 5, cfg) == 1
    short = ref[:7]  # attempt stopped before the end
    assert furthest_stage(short, quat[:7], ref, quat, 5, cfg) == 2
    tilted = np.tile([np.cos(0.5), np.sin(0.5), 0, 0], (T, 1))  # 57 deg about x: beyond 43.7 deg
    assert furthest_stage(obj, tilted, ref, quat, 5, cfg) == 1
    sym = StageConfig(lift_height=0.03, pos_limit=0.05, place_tol=0.02, symmetry_axis=(1.0, 0.0, 0.0))
    assert furthest_stage(obj, tilted, ref, quat, 5, sym) == 3  # rotation about the pen axis is ignored


def test_tracked_fraction_hand_cases():
    T, quat = 10, np.tile([1.0, 0, 0, 0], (10, 1))
    ref = _line(T, 0.01)
    cfg = StageConfig(pos_limit=0.05)
    assert tracked_fraction(ref, quat, ref, quat, cfg) == 1.0
    off = ref.copy()
    off[4:, 0] = 0.06  # misses from frame 4 on; a later return does not count
    off[8:, 0] = 0.0
    assert tracked_fraction(off, quat, ref, quat, cfg) == 0.4
    assert tracked_fraction(ref[:5], quat[:5], ref, quat, cfg) == 0.5  # stopped after 5 of 10 frames
    assert tracked_fraction(ref[:0], quat[:0], ref, quat, cfg) == 0.0


def test_writing_error_hand_cases():
    """Planned tip at (0.1, 0, 0) (tip 0.1 m along object x, object at the origin); the written pen 3, 4, 2 mm off
    on the pen-down frames: 5 mm in xy, its tip 2 mm above the table; a pen lifted 1 cm on one frame."""
    T, quat = 4, np.tile([1.0, 0, 0, 0], (4, 1))
    ref = np.zeros((T, 3))
    down = np.array([False, True, True, False])
    pos = ref + [0.003, 0.004, 0.002]
    pos[2, 2] = 0.01
    w = writing_error(pos, quat, ref, quat, down, np.array([0.1, 0.0, 0.0]))
    assert w == {"pen_down_frames": 2, "written_share": 1.0, "tip_xy_error_mean_mm": 5.0, "tip_xy_error_p95_mm": 5.0,
                 "tip_on_table_share": 0.5, "letters_covered_share": 0.0}  # the ink 5 mm from the letters: > 3 mm
    # ink on frames 0, 1 and 3 (2 mm up; frame 2 is 1 cm up), 5 mm from both planned points
    assert writing_error(pos, quat, ref, quat, down, np.array([0.1, 0.0, 0.0]), cover_radius=0.006)[
        "letters_covered_share"] == 1.0
    far = ref.copy()
    far[2] = [0.05, 0.0, 0.0]  # the second planned point 5 cm away: no ink near it
    assert writing_error(pos, quat, far, quat, down, np.array([0.1, 0.0, 0.0]), cover_radius=0.006)[
        "letters_covered_share"] == 0.5
    stopped = writing_error(pos[:2], quat[:2], ref, quat, down, np.array([0.1, 0.0, 0.0]))
    assert stopped["written_share"] == 0.5 and stopped["tip_on_table_share"] == 0.5  # the missed frame is not on it
    assert writing_error(pos, quat, ref, quat, np.zeros(T, bool), np.zeros(3)) == {"pen_down_frames": 0}
    missed = writing_error(pos, quat, ref, quat, down, np.array([0.1, 0.0, 0.0]), until=2)  # lost after frame 1
    assert missed["written_share"] == 0.5 and missed["tip_xy_error_mean_mm"] == 5.0
    assert writing_error(pos, quat, ref, quat, down, np.array([0.1, 0.0, 0.0]), until=1)["tip_xy_error_mean_mm"] is None


def test_stage_table_best_of_3_and_per_attempt():
    attempts = {"a": [0, 1, 3], "b": [2, 2, 1], "c": [0, 0, 0], "d": [3]}
    t = stage_table(attempts)
    assert t["best_of_3"]["pickup"][:2] == (3, 4) and t["best_of_3"]["grasp_pose"][:2] == (3, 4)
    assert t["best_of_3"]["place"][:2] == (2, 4)
    # 10 attempts: >=1: 1,3,2,2,1,3 -> 6; >=2: 3,2,2,3 -> 4; ==3: 2
    assert t["per_attempt"]["pickup"] == (6, 10, 0.6)
    assert t["per_attempt"]["grasp_pose"][:2] == (4, 10) and t["per_attempt"]["place"][:2] == (2, 10)
    assert "2/4 (50.0%)" in format_stage_table(t)


def test_student_obs_builder_matches_the_env_layout():
    T = 40
    pos = np.stack([np.arange(T) * 0.01, np.zeros(T), np.zeros(T)], axis=1)
    quat = np.tile([0.0, 0, 1.0, 0], (T, 1))  # 180 deg about y: the pen's tip axis (+x) points down... (-x)
    low, high = -np.ones(N_JOINTS), np.ones(N_JOINTS)
    b = StudentObsBuilder(pos, quat, low, high)
    s0 = RobotState(np.full(N_JOINTS, 0.5), np.zeros(N_JOINTS), 0.0, np.array([0.1, 0, 0]), np.array([1.0, 0, 0, 0]))
    b.reset(s0)
    obs = b.build(0, s0, None)
    st = obs["student"][0]
    assert st.shape == (736,)
    np.testing.assert_allclose(st[61:88], 0.5)  # last action = normalise(q0) = 0.5 on [-1, 1]
    np.testing.assert_allclose(st[88:88 + 81], np.concatenate([np.full(27, 0.5), np.zeros(27), np.full(27, 0.5)]),
                               rtol=1e-6)
    fut = obs["student_future"][0]
    np.testing.assert_allclose(fut[:, 0], pos[np.arange(2, 33, 2), 0] - 0.1, atol=1e-6)  # frames 2..32 rel wrist
    b.record(s0, np.full(N_JOINTS, -0.2))
    s1 = RobotState(np.full(N_JOINTS, 0.4), np.full(N_JOINTS, 0.3), 0.02, np.zeros(3), np.array([1.0, 0, 0, 0]))
    st = b.build(30, s1, None)["student"][0]
    np.testing.assert_allclose(st[61:88], -0.2, rtol=1e-6)  # the last action is the one just executed
    np.testing.assert_allclose(st[-81:], np.concatenate([np.full(27, 0.4), np.full(27, 0.3), np.full(27, -0.2)]),
                               rtol=1e-6)  # newest history step last
    fut = b.build(30, s1, None)["student_future"][0]
    assert fut[-1, 0] == pytest.approx(pos[T - 1, 0])  # clamped to the last frame
    b.path_offset = np.array([0.0, 0.05, 0.0])  # deploy.tip_feedback shifts the commanded path
    np.testing.assert_allclose(b.build(30, s1, None)["student_future"][0, :, 1], 0.05, rtol=1e-6)
    np.testing.assert_allclose(b.action_to_target(np.array([-1.0, 0.0, 1.0] + [0.0] * 24))[:3], [-1, 0, 1])


def test_writing_view_films_the_letters_upright_and_inks_only_on_the_table():
    import mujoco

    from dextag.deploy.run import Target, WritingView, pen_tip_local, sim_scene

    T = 30
    s = np.sqrt(0.5)
    quat = np.tile([s, 0, s, 0], (T, 1))  # 90 deg about y: the pen's tip axis (object +x) points down
    tip = np.array([0.0, 0.0, -np.linalg.norm(pen_tip_local("pen"))])  # the tip from the origin, world
    tips = np.column_stack([np.linspace(0.0, 0.1, T), np.zeros(T), np.full(T, 0.003)])  # a stroke along +x
    view = WritingView(Target("w", "pen", tips - tip, quat, 0, np.ones(T, bool)))
    assert view.camera.azimuth == pytest.approx(90.0) and view.camera.lookat[0] == pytest.approx(0.05)
    view.write(tips[0] - tip, quat[0])  # on the table, pointing down: ink
    view.write(tips[5] - tip + [0, 0, 0.02], quat[0])  # lifted 2 cm: none
    view.write(tips[7] - tip, np.array([1.0, 0, 0, 0]))  # lying flat: none
    view.write(tips[9] - tip, quat[0])
    assert len(view.ink) == 2
    model = sim_scene("pen")
    scene = mujoco.MjvScene(model, maxgeom=1000)
    view.draw(scene)
    assert scene.ngeom == len(view.plan_points) + 2 == 10 + 2


def test_tip_feedback_integrates_the_tip_error_on_writing_frames_hand_computed():
    from dextag.deploy.run import Target, tip_feedback
    from dextag.deploy.tip_feedback import TipFeedback, TipFeedbackConfig
    from dextag.errors import DextagError

    T = 10
    pos, quat = np.zeros((T, 3)), np.tile([1.0, 0, 0, 0], (T, 1))
    active = np.array([False] * 3 + [True] * 7)
    tip = np.array([0.1, 0.0, 0.0])  # 10 cm along the object's x axis
    fb = TipFeedback(TipFeedbackConfig(gain=2.0, proportional=0.5), pos, quat, active, tip, dt=0.02)
    # the pen 1 cm too far along +x, unturned: the tip error is (-0.01, 0, 0)
    # integral = 2 * 0.02 * -0.01 = -0.0004; offset = -0.0004 + 0.5 * -0.01 = -0.0054
    np.testing.assert_allclose(fb.update(3, [0.01, 0, 0], [1.0, 0, 0, 0]), [-0.0054, 0, 0], atol=1e-12)
    np.testing.assert_allclose(fb.update(4, [0.01, 0, 0], [1.0, 0, 0, 0]), [-0.0058, 0, 0], atol=1e-12)
    # turned 180 deg about z at the target origin: the tip 0.2 m off, the shift clamped to 5 cm
    assert np.linalg.norm(fb.update(5, [0, 0, 0], [0.0, 0, 0, 1.0])) == pytest.approx(0.05)
    off = TipFeedback(TipFeedbackConfig(gain=2.0), pos, quat, active, tip, dt=0.02)
    off.integral = np.array([0.01, 0, 0])
    np.testing.assert_allclose(off.update(0, [0.5, 0, 0], [1.0, 0, 0, 0]), [0.0096, 0, 0])  # decays off writing
    plain = Target("t", "pen", pos, quat, 3)
    assert tip_feedback(plain, TipFeedbackConfig()) is None  # off by default
    with pytest.raises(DextagError, match="expected a writing target"):
        tip_feedback(plain, TipFeedbackConfig(gain=1.0))

"""Fakes for the deploy runtime: a scripted robot, a fake clock, and the two SDK drivers."""

from __future__ import annotations

import numpy as np

from dextag.deploy.robot import JOINT_NAMES, N_JOINTS, PointCloud, RobotState


class FakeClock:
    def __init__(self):
        self.now = 0.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.now += s


class FakeRobot:
    """Joint positions follow commands instantly; `fail_at` injects a bad reading at that read count."""

    joint_names = JOINT_NAMES

    def __init__(self, clock: FakeClock, q0=None, fail_at: int | None = None, stale_at: int | None = None,
                 compute_time: float = 0.004):
        self.clock, self.q = clock, np.zeros(N_JOINTS) if q0 is None else np.asarray(q0, float).copy()
        self.sent: list[np.ndarray] = []
        self.holds = 0
        self.reads = 0
        self.fail_at, self.stale_at, self.compute_time = fail_at, stale_at, compute_time

    def connect(self):
        pass

    def read(self) -> RobotState:
        self.reads += 1
        self.clock.now += self.compute_time  # reading + inference take time
        q = self.q.copy()
        stamp = self.clock.now
        if self.fail_at is not None and self.reads >= self.fail_at:
            q[3] = np.nan
        if self.stale_at is not None and self.reads >= self.stale_at:
            stamp -= 1.0
        return RobotState(qpos=q, qvel=np.zeros(N_JOINTS), stamp=stamp, wrist_pos=np.zeros(3),
                          wrist_quat=np.array([1.0, 0, 0, 0]))

    def send(self, q):
        self.sent.append(np.asarray(q).copy())
        self.q = np.asarray(q).copy()

    def hold(self):
        self.holds += 1

    def close(self):
        pass


class FakeCloud:
    def __init__(self, clock, n=8, lost_after: int | None = None):
        self.clock, self.n, self.calls, self.lost_after = clock, n, 0, lost_after

    def get(self):
        self.calls += 1
        if self.lost_after is not None and self.calls > self.lost_after:
            return None
        return PointCloud(points=np.zeros((self.n, 3)), stamp=self.clock())


class FakeXArmAPI:
    def __init__(self, q=None, code=0):
        self.calls: list[tuple] = []
        self.q = np.zeros(7) if q is None else np.asarray(q, float)
        self.code = code

    def motion_enable(self, enable):
        self.calls.append(("motion_enable", enable))

    def set_mode(self, mode):
        self.calls.append(("set_mode", mode))

    def set_state(self, state):
        self.calls.append(("set_state", state))

    def get_joint_states(self, is_radian=True):
        return self.code, [list(self.q), [0.0] * 7, [0.0] * 7]

    def set_servo_angle_j(self, angles, is_radian=True):
        self.calls.append(("set_servo_angle_j", list(angles), is_radian))
        self.q = np.asarray(angles, float)
        return self.code

    def disconnect(self):
        self.calls.append(("disconnect",))


class FakeWujiHand:
    def __init__(self, fail_write: bool = False):
        self.q = np.zeros((5, 4))
        self.calls: list[tuple] = []
        self.fail_write = fail_write

    def write_joint_enabled(self, on):
        self.calls.append(("enabled", on))

    def read_joint_actual_position(self):
        return self.q.copy()

    def write_joint_target_position(self, q):
        if self.fail_write:
            raise IOError("USB transfer failed")
        q = np.asarray(q)
        assert q.shape == (5, 4)
        self.calls.append(("target", q.copy()))
        self.q = q.copy()

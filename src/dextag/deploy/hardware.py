"""Hardware adapters: `XArm7` (xarm-python-sdk, servo-mode joint streaming), `WujiHand` (WUJI Hand SDK,
joint targets) and `ArmHandRobot`, the 27-joint `Robot` the loop drives.

The SDKs are imported lazily, only by `connect()` of a non-dry-run adapter; `dry_run=True` never imports
them: commands are validated and logged, and readings echo the last command (for rehearsing a run).
Each adapter takes an optional `driver` (the SDK object) so tests run with fakes.

SDK calls used (xarm-python-sdk 1.18, `xarm.wrapper.XArmAPI(ip, is_radian=True)`): `motion_enable`,
`set_mode(1)` (servo: `set_servo_angle_j` streams joint targets without planning), `set_state(0)`,
`get_joint_states(is_radian=True) -> (code, [pos, vel, effort])`, `set_state(4)` (stop),
`disconnect`. WUJI Hand 1 (`wujihandpy.Hand()`, the control SDK of this hand; `wuji-sdk` streams the
glove and Hand 2): `write_joint_enabled(bool)`, `read_joint_actual_position() -> (5,4)`,
`write_joint_target_position((5,4))`, finger-major, the MJCF joint order.

Never a half-sent command: `ArmHandRobot.send` validates the full (27,) target (shape, finite, both
adapters connected and healthy) before either part is sent; if the second send fails after the first
succeeded, both are told to hold and the error propagates (the loop stops).
"""

from __future__ import annotations

import importlib
import time
from typing import Any, Callable

import numpy as np

from dextag.deploy.robot import N_JOINTS, JOINT_NAMES, RobotState, SensorLost
from dextag.errors import DextagError

N_ARM, N_HAND = 7, 20


def _lazy(module: str, attr: str, pip_name: str) -> Any:
    try:
        return getattr(importlib.import_module(module), attr)
    except ImportError as err:
        raise DextagError(f"deploy:{module}: expected the {pip_name!r} package (pip install {pip_name}), "
                          f"found it missing ({err}); use --dry-run to rehearse without hardware") from None


class XArm7:
    """7 arm joints, rad. `ip` of the controller; `driver` replaces `XArmAPI(ip)` (tests)."""

    def __init__(self, ip: str = "192.168.1.185", dry_run: bool = False, driver: Any = None,
                 clock: Callable[[], float] = time.monotonic):
        self.ip, self.dry_run, self.driver, self.clock = ip, dry_run, driver, clock
        self.connected = False
        self.last_command: np.ndarray | None = None
        self.sent: list[np.ndarray] = []

    def connect(self, q_init: np.ndarray | None = None) -> None:
        if not self.dry_run:
            if self.driver is None:
                self.driver = _lazy("xarm.wrapper", "XArmAPI", "xarm-python-sdk")(self.ip, is_radian=True)
            self.driver.motion_enable(enable=True)
            self.driver.set_mode(1)
            self.driver.set_state(0)
        elif q_init is not None:
            self.last_command = np.asarray(q_init, np.float64).copy()
        self.connected = True

    def read(self) -> tuple[np.ndarray, np.ndarray, float]:
        if self.dry_run:
            q = np.zeros(N_ARM) if self.last_command is None else self.last_command
            return q.copy(), np.zeros(N_ARM), self.clock()
        code, states = self.driver.get_joint_states(is_radian=True)
        if code != 0:
            raise SensorLost(f"xArm get_joint_states returned code {code}")
        return np.asarray(states[0][:N_ARM], np.float64), np.asarray(states[1][:N_ARM], np.float64), self.clock()

    def send(self, q: np.ndarray) -> None:
        q = np.asarray(q, np.float64)
        if not self.dry_run:
            code = self.driver.set_servo_angle_j(angles=q.tolist(), is_radian=True)
            if code != 0:
                raise RuntimeError(f"xArm set_servo_angle_j returned code {code}")
        self.last_command = q.copy()
        self.sent.append(q.copy())

    def hold(self) -> None:
        if not self.dry_run and self.driver is not None:
            self.driver.set_state(4)  # stop: the controller holds its current position

    def close(self) -> None:
        if not self.dry_run and self.driver is not None:
            self.driver.disconnect()
        self.connected = False


class WujiHand:
    """20 hand joints, rad, MJCF order (finger-major, joint1..4). `driver` replaces `wujihandpy.Hand()`."""

    def __init__(self, dry_run: bool = False, driver: Any = None, clock: Callable[[], float] = time.monotonic):
        self.dry_run, self.driver, self.clock = dry_run, driver, clock
        self.connected = False
        self.last_command: np.ndarray | None = None
        self._last_read: tuple[np.ndarray, float] | None = None
        self.sent: list[np.ndarray] = []

    def connect(self, q_init: np.ndarray | None = None) -> None:
        if not self.dry_run:
            if self.driver is None:
                self.driver = _lazy("wujihandpy", "Hand", "wujihandpy")()
            self.driver.write_joint_enabled(True)
        elif q_init is not None:
            self.last_command = np.asarray(q_init, np.float64).copy()
        self.connected = True

    def read(self) -> tuple[np.ndarray, np.ndarray, float]:
        now = self.clock()
        if self.dry_run:
            q = np.zeros(N_HAND) if self.last_command is None else self.last_command
            return q.copy(), np.zeros(N_HAND), now
        q = np.asarray(self.driver.read_joint_actual_position(), np.float64).reshape(-1)
        if q.shape != (N_HAND,):
            raise SensorLost(f"WUJI hand reading: expected 20 joint positions, found {q.size}")
        # the SDK reports positions only: velocity by finite difference of consecutive reads
        qd = np.zeros(N_HAND)
        if self._last_read is not None and now > self._last_read[1]:
            qd = (q - self._last_read[0]) / (now - self._last_read[1])
        self._last_read = (q, now)
        return q, qd, now

    def send(self, q: np.ndarray) -> None:
        q = np.asarray(q, np.float64)
        if not self.dry_run:
            self.driver.write_joint_target_position(q.reshape(5, 4))
        self.last_command = q.copy()
        self.sent.append(q.copy())

    def hold(self) -> None:
        if not self.dry_run and self.driver is not None:
            q = np.asarray(self.driver.read_joint_actual_position(), np.float64).reshape(5, 4)
            self.driver.write_joint_target_position(q)

    def close(self) -> None:
        if not self.dry_run and self.driver is not None:
            self.driver.write_joint_enabled(False)
        self.connected = False


class ArmHandRobot:
    """The 27-joint `Robot`: arm joints 0..6, hand joints 7..26 (`JOINT_NAMES`)."""

    joint_names = JOINT_NAMES

    def __init__(self, arm: XArm7, hand: WujiHand, q_init: np.ndarray | None = None):
        self.arm, self.hand, self.q_init = arm, hand, q_init
        self.healthy = True

    def connect(self) -> None:
        q0 = None if self.q_init is None else np.asarray(self.q_init, np.float64)
        self.arm.connect(None if q0 is None else q0[:N_ARM])
        self.hand.connect(None if q0 is None else q0[N_ARM:])

    def read(self) -> RobotState:
        qa, va, ta = self.arm.read()
        qh, vh, th = self.hand.read()
        return RobotState(qpos=np.concatenate([qa, qh]), qvel=np.concatenate([va, vh]), stamp=min(ta, th))

    def send(self, q_target: np.ndarray) -> None:
        q = np.asarray(q_target, np.float64)
        if q.shape != (N_JOINTS,) or not np.isfinite(q).all():
            raise ValueError(f"ArmHandRobot.send: expected ({N_JOINTS},) finite rad, found {q.shape}")
        if not (self.healthy and self.arm.connected and self.hand.connected):
            raise RuntimeError("ArmHandRobot.send: an adapter is disconnected or failed; nothing sent")
        self.arm.send(q[:N_ARM])
        try:
            self.hand.send(q[N_ARM:])
        except BaseException:
            self.healthy = False
            self.hold()
            raise

    def hold(self) -> None:
        for part in (self.arm, self.hand):
            try:
                part.hold()
            except Exception:  # holding must reach the other part even if one link is down
                pass

    def close(self) -> None:
        self.arm.close()
        self.hand.close()

"""`dextag deploy replay LOG [--attempt K] [--tolerance RAD] [--plot PNG]`: a deploy log's commands played back in sim.

The attempt's scene is rebuilt from the log (object, target start pose; for a sim run also the `SimRobot`
config, placement offset, noise seed and start joints), the logged commands are sent in order, and the
joints the sim measures before each command are compared with the logged measured joints. A sim log must
reproduce within `--tolerance` (exit 1 otherwise: the run is not reproducible); a hardware log starts the sim
at the robot's first measured joints and reports how far the sim's tracking of the same commands is from the
real robot's (no pass/fail: that is the sim-to-real gap).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro
from tyro.conf import Positional

from dextag.deploy.log import LoggedAttempt, read_deploy_log
from dextag.deploy.robot import JOINT_NAMES
from dextag.deploy.run import sim_scene
from dextag.deploy.sim_robot import SimRobot, SimRobotConfig
from dextag.errors import DextagError


@dataclass
class ReplayArgs:
    log: Positional[Path]  # a deploy log (.mcap)
    attempt: int = 0
    tolerance: float = 1e-4  # rad: a sim log's replay must reproduce its measured joints this closely
    plot: Path | None = None  # PNG: logged vs replayed joints of the arm


@dataclass
class ReplayResult:
    steps: int
    max_error: float  # rad, max over steps and joints of |q_replay - q_logged|
    worst_joint: str
    worst_step: int
    q_replay: np.ndarray  # (n,27)
    from_sim: bool


def replay_attempt(a: LoggedAttempt) -> ReplayResult:
    model = sim_scene(a.object)
    sim = a.sim
    if sim is not None:
        cfg = SimRobotConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in sim["robot"].items()})
        start = None if sim["start_qpos"] is None else np.asarray(sim["start_qpos"])
    else:
        cfg, start = SimRobotConfig(), (a.q_measured[0] if len(a.q_measured) else None)
    robot = SimRobot(model, cfg)
    robot.reset(a.start_pos, a.start_quat, qpos=start)
    robot.read()  # the loop's first reading (noise draws stay in step)
    replay = []
    for cmd in a.q_commanded:
        replay.append(robot.read().qpos)
        robot.send(cmd)
    q = np.array(replay).reshape(-1, 27)
    if not len(q):
        raise DextagError(f"attempt {a.attempt}: expected logged steps, found none")
    err = np.abs(q - a.q_measured)
    step, joint = np.unravel_index(int(err.argmax()), err.shape)
    return ReplayResult(len(q), float(err.max()), JOINT_NAMES[joint], int(step), q, sim is not None)


def _plot(path: Path, a: LoggedAttempt, r: ReplayResult) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dextag.utils.atomic import atomic_path

    t = a.stamps - a.stamps[0]
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for j in range(7):
        axes[0].plot(t, a.q_measured[:, j], lw=1.2, label=JOINT_NAMES[j])
        axes[0].plot(t, r.q_replay[:, j], "k--", lw=0.7)
    axes[0].set_ylabel("arm joints, rad (dashed: replay)")
    axes[0].legend(fontsize=6, ncol=7)
    axes[1].plot(t, np.abs(r.q_replay - a.q_measured).max(axis=1))
    axes[1].set_ylabel("max |replay - logged|, rad")
    axes[1].set_xlabel("s")
    for e in a.events:
        if e.get("step") is not None and e["step"] < len(t):
            for ax in axes:
                ax.axvline(t[e["step"]], color="grey", lw=0.5)
            axes[0].text(t[e["step"]], axes[0].get_ylim()[1], e["kind"], fontsize=6, rotation=90, va="top")
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str]) -> int:
    args = tyro.cli(ReplayArgs, args=argv, prog="dextag deploy replay")
    log = read_deploy_log(args.log)
    ids = [a.attempt for a in log.attempts]
    if args.attempt not in ids:
        raise DextagError(f"{args.log}:attempt: expected one of {ids}, found {args.attempt}")
    a = log.attempts[ids.index(args.attempt)]
    r = replay_attempt(a)
    what = "sim run" if r.from_sim else f"{log.header.get('robot')} run (sim vs robot)"
    print(f"replayed {r.steps} commands of attempt {a.attempt} ({what}, {a.object}): max |q_replay - q_logged| = "
          f"{r.max_error:.3g} rad ({r.worst_joint}, step {r.worst_step})")
    if args.plot is not None:
        print(f"wrote {_plot(args.plot, a, r)}")
    if r.from_sim and r.max_error > args.tolerance:
        print(f"not reproduced: above the tolerance {args.tolerance:g} rad")
        return 1
    return 0

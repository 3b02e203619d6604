"""`dextag bench sim`: control steps/s of bare physics, + tactile, + full read-out, measured in one run.

    dextag bench sim --envs 256,1024 --backend cpu [--substeps 4] [--object pen] [--steps 60] [--rounds 3]

Phases (each a block of `--steps` control steps, the blocks interleaved for `--rounds` rounds, the median
rate of each phase reported, so load changes on a shared machine hit all phases alike):
- physics: write ctrl, `substeps` physics steps (no read-out stage);
- tactile: `Backend.step` + the tactile sensor's pose inputs + `TactileSensor.update`;
- full: `Backend.step` + `Backend.state()` (the whole `SimState`) + `TactileSensor.update`.
`--pose home` starts at the scene's home keyframe (hand 0.35 m above the pen: the tactile sensor culls
everything); `--pose press` puts the palm face down across the pen, commanded 12 mm into it, with random
finger targets, so every world has tens of points in contact (the sensor's realistic load).
Steps = control steps summed over worlds. `*_cpu_time` ratios use process CPU seconds instead of wall
seconds (robust to other jobs on a shared machine; they include any spinning of mujoco's thread pool). Controls: the home pose plus uniform noise (±0.05 rad arm,
±0.4 rad hand), 8 pre-drawn sets cycled. One JSON line per world count (the last one is the last count),
each appended to BENCHMARKS.md through `dextag.utils.bench.record`.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

import numpy as np
import torch
import tyro

from dextag.assets.ik import palm_ik
from dextag.assets.objects import get_object
from dextag.assets.scene import build_scene
from dextag.constants import CONTROL_SUBSTEPS, N_ARM_JOINTS
from dextag.errors import DextagError
from dextag.geometry import mat_to_quat
from dextag.sim.backend import make_backend
from dextag.sim.model import prepare_model
from dextag.tactile.points import tactile_points
from dextag.tactile.sensor import TactileSensor
from dextag.utils.bench import record


@dataclass
class Args:
    """Benchmark the simulation backends."""

    envs: str = "256,1024"  # comma-separated world counts
    backend: str = "cpu"  # cpu | warp
    substeps: int = CONTROL_SUBSTEPS  # physics steps per control step (the env's default)
    object: str = "pen"
    steps: int = 40  # control steps per phase block
    rounds: int = 3  # interleaved (physics, tactile, full) rounds
    warmup: int = 20  # control steps before timing
    threads: int = 0  # CPU threads for mujoco.batch (0 = all cores)
    torch_threads: int = 1  # torch intra-op threads; >1 contends with mujoco's pool on small CPUs
    cull: bool = True  # bounding-sphere culling in the tactile sensor (False: every point queried)
    pose: str = "home"  # home (hand 0.35 m above the pen) | press (palm pressed onto the pen: contact-rich)
    seed: int = 0
    record: bool = True  # append to BENCHMARKS.md


def _scene(obj_name: str):
    obj = get_object(obj_name)
    return build_scene(obj), obj


def _press_pose(sim, backend) -> np.ndarray:
    """Arm joints (7,) putting the palm face down across the pen, commanded 12 mm into it (arm IK)."""
    # palm frame in world: palmar normal (+x) down, fingers (+z) along +y, across the pen (world x)
    rot = torch.tensor([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]], dtype=torch.float64)
    target = np.array([0.0, -0.04, 0.0161])  # palm origin: face 14 mm off the origin, pen top at 14 mm
    q_arm, err = palm_ik(sim.model, target, mat_to_quat(rot).numpy())
    if err > 1e-3:
        raise DextagError(f"bench sim:--pose press: arm IK did not reach the press pose (error {err:.3g})")
    return q_arm


def _rate(fn, n_steps: int, num_envs: int, sync) -> tuple[float, float]:
    """(steps per wall second, steps per process-CPU second) of n_steps calls of fn."""
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(n_steps):
        fn(k)
    sync()
    steps = n_steps * num_envs
    return steps / (time.perf_counter() - t0), steps / max(time.process_time() - c0, 1e-9)


def bench_one(args: Args, num_envs: int) -> dict:
    spec, obj = _scene(args.object)
    sim = prepare_model(spec)
    kw = {"nthread": args.threads} if args.backend == "cpu" else {}
    backend = make_backend(args.backend, sim, num_envs, args.substeps, object_parts=obj.parts, **kw)
    points = tactile_points()
    sensor = TactileSensor(points, obj, body_names=backend.hand_body_names, device=backend.device,
                           margin=0.002 if args.cull else 1e3)
    rng = np.random.default_rng(args.seed)
    home = sim.model.key_ctrl[0].copy() if sim.model.nkey else np.zeros(sim.nu)
    arm_noise = 0.05
    if args.pose == "press":
        start = backend.state().clone()
        start.qpos[:, :N_ARM_JOINTS] = torch.as_tensor(_press_pose(sim, backend), dtype=torch.float32)
        backend.reset(torch.ones(num_envs, dtype=torch.bool), start)
        home[:N_ARM_JOINTS] = start.qpos[0, :N_ARM_JOINTS].numpy()
        arm_noise = 0.01
    lo, hi = sim.model.actuator_ctrlrange[:, 0], sim.model.actuator_ctrlrange[:, 1]
    noise = np.r_[np.full(N_ARM_JOINTS, arm_noise), np.full(sim.nu - N_ARM_JOINTS, 0.4)]
    ctrls = [torch.tensor(np.clip(home + rng.uniform(-noise, noise, (num_envs, sim.nu)), lo, hi),
                          dtype=torch.float32, device=backend.device) for _ in range(8)]
    sync = getattr(backend, "synchronize", lambda: None)
    active, touching_points = [], []

    def physics(k):
        backend.physics_step(ctrls[k % 8])

    def tactile(k):
        backend.step(ctrls[k % 8])
        data = sensor.update(*backend.poses())
        if k == 0:
            active.append(float((data.force > 0).any(dim=1).float().mean()))
            touching_points.append(float((data.force > 0).sum(dim=1).float().mean()))

    def full(k):
        backend.step(ctrls[k % 8])
        s = backend.state()
        sensor.update(s.hand_body_pos, s.hand_body_quat, s.object_pos, s.object_quat)

    for k in range(args.warmup):
        full(k)
    rates: dict[str, list[float]] = {"physics": [], "tactile": [], "full": []}
    cpu_rates: dict[str, list[float]] = {"physics": [], "tactile": [], "full": []}
    for _ in range(args.rounds):
        for name, fn in (("physics", physics), ("tactile", tactile), ("full", full)):
            wall, cpu = _rate(fn, args.steps, num_envs, sync)
            rates[name].append(wall)
            cpu_rates[name].append(cpu)
    med = {k: statistics.median(v) for k, v in rates.items()}
    cpu_med = {k: statistics.median(v) for k, v in cpu_rates.items()}
    bad = int(backend.state().bad.sum())
    return {
        "backend": args.backend, "envs": num_envs, "substeps": args.substeps,
        "physics_steps_per_s": round(med["physics"], 1),
        "tactile_steps_per_s": round(med["tactile"], 1),
        "full_steps_per_s": round(med["full"], 1),
        "tactile_over_physics": round(med["tactile"] / med["physics"], 3),
        "full_over_physics": round(med["full"] / med["physics"], 3),
        "physics_substeps_per_s": round(med["physics"] * args.substeps, 1),
        "object": args.object, "tactile_points": int(sensor.num_points),
        "cull": args.cull, "pose": args.pose, "worlds_touching": round(statistics.mean(active), 3) if active else 0.0,
        "points_touching_per_world": round(statistics.mean(touching_points), 1) if touching_points else 0.0,
        "threads": getattr(backend, "nthread", None), "torch_threads": torch.get_num_threads(), "device": str(backend.device), "bad_worlds": bad,
        # per process-CPU second: less sensitive to other jobs on a shared machine than wall time
        "physics_steps_per_cpu_s": round(cpu_med["physics"], 1),
        "full_steps_per_cpu_s": round(cpu_med["full"], 1),
        "full_over_physics_cpu_time": round(cpu_med["full"] / cpu_med["physics"], 3),
        "tactile_over_physics_cpu_time": round(cpu_med["tactile"] / cpu_med["physics"], 3),
        "rounds": {k: [round(x, 1) for x in v] for k, v in rates.items()},
    }


def main(argv: list[str]) -> int:
    args = tyro.cli(Args, args=argv)
    if args.pose not in ("home", "press"):
        raise DextagError(f"bench sim:--pose: expected home or press, found {args.pose!r}")
    if args.backend not in ("cpu", "warp"):
        raise DextagError(f"bench sim:--backend: expected cpu or warp, found {args.backend!r}")
    try:
        counts = [int(x) for x in args.envs.split(",") if x.strip()]
    except ValueError:
        raise DextagError(f"bench sim:--envs: expected comma-separated integers, found {args.envs!r}") from None
    if not counts or min(counts) < 1 or args.steps < 1 or args.rounds < 1 or args.substeps < 1:
        raise DextagError(f"bench sim: expected positive --envs/--steps/--rounds/--substeps, found envs={counts}, "
                          f"steps={args.steps}, rounds={args.rounds}, substeps={args.substeps}")
    if args.torch_threads > 0:
        torch.set_num_threads(args.torch_threads)
    for n in counts:
        record("sim", bench_one(args, n), append=args.record)
    return 0

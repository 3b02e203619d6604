"""`dextag bench env`: full TrackingEnv steps/s (random actions) against bare physics, in the same run.

Bare physics = the same backend's `physics_step` (ctrl write + `substeps` mj_step, no read-out, no tactile,
no rewards). Steps are control steps summed over worlds. The last output line is the JSON result.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from types import SimpleNamespace

import torch
import tyro

from dextag.assets.objects import get_object
from dextag.assets.scene import build_scene
from dextag.envs.config import TrackingEnvConfig
from dextag.envs.reference import ReferenceSet
from dextag.envs.scene import build_tactile_sensor, joint1_pivot
from dextag.envs.tracking import TrackingEnv
from dextag.errors import DextagError
from dextag.sim.backend import make_backend
from dextag.sim.model import prepare_model
from dextag.tactile.sensor import TactileSensor
from dextag.utils.bench import record


@dataclass
class Args:
    """Benchmark the tracking env at `envs` worlds."""

    envs: int = 1024
    steps: int = 30  # timed control steps (each of env and bare physics)
    warmup: int = 5
    backend: str = "cpu"
    object: str = "pen"
    variant: str = "full"
    substeps: int = 4
    refs: str | None = None  # reference HDF5; default: references holding the scene's home pose (200 frames)
    seed: int = 0
    near_reference: float = 0.0  # > 0: actions = reference action + this * N(0,1) (few resets) instead of uniform
    no_record: bool = False  # do not append to BENCHMARKS.md


def build(args: Args):
    """The env and its backend for the benchmark; tactile points from the package, else a stand-in."""
    obj = get_object(args.object)
    sim_model = prepare_model(build_scene(obj))
    backend = make_backend(args.backend, sim_model, args.envs, args.substeps, object_parts=obj.parts)
    if args.refs:
        refs = ReferenceSet.from_file(args.refs)
    else:
        refs = ReferenceSet.hold(backend.state().index(torch.zeros(4, dtype=torch.long)), args.object, 200,
                                 object_parts=obj.parts)
    try:
        sensor, points = build_tactile_sensor(obj, backend.hand_body_names, "cpu"), "packaged"
    except DextagError:
        import numpy as np

        # stand-in until dextag.tactile.points exists: 700 points spread over the hand bodies' origins
        names = backend.hand_body_names
        body = [names[i % len(names)] for i in range(700)]
        pts = SimpleNamespace(body=body, pos=np.random.default_rng(0).normal(0, 0.005, (700, 3)),
                              pixel=np.arange(700) % 768)
        sensor, points = TactileSensor(pts, obj, body_names=names), "stand-in (700 points at body origins)"
    cfg = TrackingEnvConfig(object=args.object, num_envs=args.envs, variant=args.variant, substeps=args.substeps,
                            backend=args.backend, seed=args.seed, print_spec=False)
    env = TrackingEnv(cfg, refs, backend=backend, ctrl_range=sim_model.model.actuator_ctrlrange,
                      tactile_sensor=sensor, symmetry_axis=obj.symmetry_axis, pivot=joint1_pivot(sim_model.model))
    return env, backend, points


def main(argv: list[str]) -> int:
    args = tyro.cli(Args, args=argv)
    if args.envs < 1 or args.steps < 1:
        raise DextagError(f"bench env:--envs/--steps: expected >= 1, found {args.envs}/{args.steps}")
    env, backend, points = build(args)
    g = torch.Generator().manual_seed(args.seed)
    lo, hi = env.ctrl_low.numpy(), env.ctrl_high.numpy()

    def physics(n):
        for _ in range(n):
            u = torch.rand(args.envs, 27, generator=g).numpy()
            backend.physics_step(lo + u * (hi - lo))

    def env_steps(n):
        resets = 0
        for _ in range(n):
            if args.near_reference > 0:
                a = env.reference_action() + args.near_reference * torch.randn(args.envs, 27, generator=g)
            else:
                a = torch.rand(args.envs, 27, generator=g) * 2 - 1
            _, _, done, _ = env.step(a)
            resets += int(done.sum())
        return resets

    env.reset()
    physics(args.warmup)
    t0 = time.perf_counter()
    physics(args.steps)
    t_phys = time.perf_counter() - t0
    env.reset()
    env_steps(args.warmup)
    t0 = time.perf_counter()
    resets = env_steps(args.steps)
    t_env = time.perf_counter() - t0
    phys_sps = args.envs * args.steps / t_phys
    env_sps = args.envs * args.steps / t_env
    record("env", {
        "backend": args.backend, "object": args.object, "variant": args.variant, "envs": args.envs,
        "substeps": args.substeps, "steps": args.steps, "tactile_points": points,
        "actions": f"reference + {args.near_reference} N(0,1)" if args.near_reference > 0 else "uniform [-1, 1]",
        "resets_per_step": round(resets / args.steps, 1), "load_avg_1min": round(os.getloadavg()[0], 2),
        "env_steps_per_s": round(env_sps, 1), "physics_steps_per_s": round(phys_sps, 1),
        "env_over_physics": round(env_sps / phys_sps, 3),
    }, append=not args.no_record)
    return 0

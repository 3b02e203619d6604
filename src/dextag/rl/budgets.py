"""Training budget presets: env-step counts, env counts and the wall time they were sized for.

A budget is a number of env steps (transitions, all envs together). `iterations(budget, num_envs,
steps_per_env)` turns it into PPO iterations for rsl_rl. `--budget <int>` takes a raw env-step count
with the `cpu` preset's env layout. The networks and learner come from the preset (`rl.tasks.PRESETS`).

| preset  | env steps   | envs | steps/env | iterations | sized for |
|---------|-------------|------|-----------|------------|-----------|
| `smoke` | 256         | 16   | 8         | 2          | < 1 min anywhere (checks the wiring, learns nothing) |
| `demo`  | 786 432     | 1024 | 24        | 32         | `make demo` |
| `cpu`   | 8 011 776   | 1024 | 24        | 326        | <= 1 h on 2 CPU cores with the `cpu` preset's learner (results/README.md: measured rates) |
| `gpu`   | 40 960 000  | 4096 | 24        | 417        | ~1 h on one GPU (an estimate: no GPU measured yet) |
| `paper` | 614 400 000 | 4096 | 24        | 6 250      | the paper: 24 h on one L40S |
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dextag.errors import DextagError


@dataclass(frozen=True)
class Budget:
    name: str
    env_steps: int
    num_envs: int
    steps_per_env: int
    wall_time: str  # expected, as documented above

    @property
    def iterations(self) -> int:
        return iterations(self.env_steps, self.num_envs, self.steps_per_env)

    @property
    def vec_steps(self) -> int:
        """Steps of the vectorised env over the run (every env steps once per vec step)."""
        return self.iterations * self.steps_per_env


def curriculum_schedule(schedule: tuple[tuple[int, float], ...], budget: Budget) -> tuple[tuple[int, float], ...]:
    """A (vec step, value) curriculum given for the paper's run, compressed to `budget`'s length.

    The paper tightens the table-force limit after 10 k / 20 k steps of a 614 M-step run (the first ~13 %);
    a CPU budget has a few hundred vec steps, so unscaled it would train under the loosest limit throughout
    and be judged at evaluation under the tightest (measured: 6/12 pickups of a 49 k-step policy ended by
    table force). The same fraction of every run is spent on each stage.
    """
    frac = min(budget.vec_steps / BUDGETS["paper"].vec_steps, 1.0)
    return tuple((int(round(step * frac)), value) for step, value in schedule)


BUDGETS: dict[str, Budget] = {
    "smoke": Budget("smoke", 2 * 8 * 16, 16, 8, "< 1 min"),
    "demo": Budget("demo", 32 * 1024 * 24, 1024, 24, "~6 min on 2 CPU cores (`make demo`)"),
    "cpu": Budget("cpu", 326 * 1024 * 24, 1024, 24, "<= 1 h on 2 CPU cores"),
    "gpu": Budget("gpu", 40_960_000, 4096, 24, "~1 h on one GPU"),
    "paper": Budget("paper", 614_400_000, 4096, 24, "~24 h on one L40S"),
}


def iterations(env_steps: int, num_envs: int, steps_per_env: int) -> int:
    """PPO iterations that cover at least `env_steps` transitions (>= 1)."""
    return max(1, math.ceil(env_steps / (num_envs * steps_per_env)))


def resolve_budget(spec: str) -> Budget:
    """`smoke|cpu|gpu|paper` or a positive integer of env steps (with the `cpu` preset's env layout)."""
    if spec in BUDGETS:
        return BUDGETS[spec]
    try:
        steps = int(spec.replace("_", ""))
    except ValueError:
        steps = -1
    if steps <= 0:
        raise DextagError(f"--budget: expected one of {', '.join(BUDGETS)} or a positive env-step count, found {spec!r}")
    cpu = BUDGETS["cpu"]
    return Budget(str(steps), steps, cpu.num_envs, cpu.steps_per_env, "see the cpu preset's rate")

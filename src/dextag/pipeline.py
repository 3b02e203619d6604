"""`dextag demo`: the whole pipeline on the embedded default, ending in `report.md` / `report.html`.

Each stage is one `dextag` command run in a subprocess (so a stage is exactly what a user would type,
and a crash in one stage cannot corrupt another). Finished stages are recorded in `stages.json`;
re-running skips them, so the demo is resumable. `--skip a,b` leaves stages out, `--redo a` runs again.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import tyro

from dextag.errors import DextagError
from dextag.report import write_report
from dextag.utils.atomic import write_text_atomic


# committed pen-pickup teacher (results/paper_noise): 7/12 pens lifted on its own (seed-0) demos at 2 M env steps
SHIPPED_TEACHERS = {"pen": "results/paper_noise/pen-pickup_s0_2M_pull"}


def teacher_init(cfg: "DemoConfig") -> str | None:
    if cfg.init_from == "auto":
        return SHIPPED_TEACHERS.get(cfg.object)
    return None if cfg.init_from == "none" else cfg.init_from


@dataclasses.dataclass
class DemoConfig:
    """The embedded default: small enough for a laptop CPU (≤ 15 min on 2 cores, install included)."""

    out: Path = Path("runs/demo")
    """Folder for every output of the demo."""
    object: str = "pen"
    """Object of the synthetic demonstrations (the teacher trains on its pickup task)."""
    n_demos: int = 12
    """Synthetic demonstrations to generate."""
    noise: str = "paper"
    """Measurement-noise level of the synthetic glove, tracker and pose estimator."""
    physics: bool = True
    """Generate the demos in physics (`dextag data synth`'s default: plans redrawn until they hold in MuJoCo;
    ~5 s per pen demo on the 2-core box, ~45 s per hammer demo)."""
    train_task: str | None = None
    """Task the teacher is trained on; default `<object>-pickup` (the short-horizon pickup task fits a CPU budget)."""
    train_budget: str = "demo"
    """PPO budget: a preset (smoke|demo|cpu|gpu|paper) or env steps (`dextag.rl.budgets`)."""
    init_from: str = "auto"
    """The teacher the demo's teacher starts from: `auto` = the committed one of the demo's object
    (`SHIPPED_TEACHERS`, trained by the command in its folder's README on other demos, seed 0), `none` = from
    scratch, or a run folder (paths relative to the repository root). At the demo's budget, from scratch lifted 1 of
    12 pens (replay 0), fine-tuned from the shipped pen teacher 3 of 12 (`make demo`, fresh clone, 2026-12-21)."""
    data_seed: int = 1
    """Seed of the demo's synthetic demonstrations (not the shipped teacher's seed 0)."""
    preset: str = "cpu"
    """Teacher recipe (`dextag train --preset`): `cpu` (residual actions, correlated exploration, no augmentation)
    is the one measured to learn on a CPU; `paper` is the paper's settings."""
    distill_budget: str = "smoke"
    """DAgger budget preset."""
    seed: int = 0
    skip: tuple[str, ...] = ()
    """Stages to leave out."""
    redo: tuple[str, ...] = ()
    """Stages to run again even if finished."""


@dataclasses.dataclass
class Stage:
    name: str
    title: str
    argv: list[str]
    outputs: list[str]  # paths (as the command sees them) that must exist after the stage


def stages(cfg: DemoConfig) -> list[Stage]:
    o = cfg.out
    data, refs, train = o / "data" / f"{cfg.object}.h5", o / "data" / f"{cfg.object}_refs.h5", o / "train"
    s = str
    return [
        Stage("synth", "synthetic glove recordings → import → background calibration",
              ["data", "synth", "--object", cfg.object, "--n", s(cfg.n_demos), "--noise", cfg.noise,
               "--seed", s(cfg.data_seed), "--out", s(data)] + ([] if cfg.physics else ["--no-physics"]), [s(data)]),
        Stage("validate", "schema validation", ["data", "validate", s(data)], []),
        Stage("inspect", "dataset table", ["data", "inspect", s(data), "--out", s(o / "inspect.md")],
              [s(o / "inspect.md")]),
        Stage("plots", "tactile strips and trajectories",
              ["data", "plot", s(data), "--demo", "0", "--out", s(o / "plots")], [s(o / "plots")]),
        Stage("layout", "glove layout picture", ["data", "plot-layout", "--out", s(o / "glove_layout.png")],
              [s(o / "glove_layout.png")]),
        Stage("qa", "dataset QA report", ["data", "qa", s(data), "--out", s(o / "qa")], [s(o / "qa")]),
        Stage("retarget", "kinematic retargeting → 27-D references", ["retarget", s(data), "--out", s(refs)],
              [s(refs)]),
        Stage("scene", "scene picture with tactile points",
              ["scene", "show", "--object", cfg.object, "--points", "--out", s(o / "scene.png")], [s(o / "scene.png")]),
        Stage("train", "tactile-guided teacher (PPO)",
              ["train", "--task", cfg.train_task or f"{cfg.object}-pickup", "--refs", s(refs), "--preset", cfg.preset,
               "--budget", cfg.train_budget, "--seed", s(cfg.seed), "--out", s(train), "--quiet"]
              + (["--init-from", init] if (init := teacher_init(cfg)) else []),
              [s(train)]),
        Stage("eval", "evaluation vs the open-loop replay floor", ["eval", s(train), "--floor", "--video", "3"],
              [s(train / "eval")]),
        Stage("distill", "DAgger student (tactile-free, point cloud)",
              ["distill", s(train), "--budget", cfg.distill_budget, "--out", s(o / "student"), "--quiet"],
              [s(o / "student")]),
        Stage("distill-eval", "student evaluation (object-only terminations)", ["distill", "--eval", s(o / "student")],
              [s(o / "student")]),
        Stage("traj", "rule-based writing trajectory", ["traj", "pen", "--plan.text", "HELLO",
              "--out", s(o / "traj" / "hello.h5")], [s(o / "traj" / "hello.h5")]),
    ]


def _load_state(path: Path) -> dict:
    if path.exists():
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError:
            return {}
    return {}


def _run_stage(stage: Stage, log_path: Path) -> tuple[int, float]:
    start = time.perf_counter()
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    with open(log_path, "w") as log:
        proc = subprocess.run([sys.executable, "-m", "dextag.cli", *stage.argv], stdout=log,
                              stderr=subprocess.STDOUT, env=env)
    return proc.returncode, time.perf_counter() - start


def run_stages(all_stages: list[Stage], out: Path, skip=(), redo=()) -> dict:
    """Run stages in order, skipping finished ones (recorded in `out/stages.json`); returns the state."""
    from rich.console import Console

    console = Console()
    out.mkdir(parents=True, exist_ok=True)
    (out / "logs").mkdir(exist_ok=True)
    state_path = out / "stages.json"
    state = _load_state(state_path)
    unknown = (set(skip) | set(redo)) - {s.name for s in all_stages}
    if unknown:
        raise DextagError(f"unknown stage(s) {sorted(unknown)}; stages are {[s.name for s in all_stages]}")
    for i, stage in enumerate(all_stages, 1):
        prefix = f"[{i:2d}/{len(all_stages)}] {stage.name:<9}"
        if stage.name in skip:
            console.print(f"{prefix} [yellow]skipped[/]")
            state[stage.name] = {"status": "skipped"}
            continue
        if state.get(stage.name, {}).get("status") == "done" and stage.name not in redo:
            console.print(f"{prefix} [green]done earlier[/] ({state[stage.name]['seconds']:.1f} s)")
            continue
        with console.status(f"{prefix} {stage.title} …"):
            code, seconds = _run_stage(stage, out / "logs" / f"{stage.name}.log")
        missing = [p for p in stage.outputs if not Path(p).exists()] if code == 0 else []
        ok = code == 0 and not missing
        state[stage.name] = {"status": "done" if ok else "failed", "seconds": round(seconds, 2),
                             "command": "dextag " + " ".join(stage.argv)}
        write_text_atomic(state_path, json.dumps(state, indent=2))
        if not ok:
            tail = (out / "logs" / f"{stage.name}.log").read_text().strip().splitlines()[-5:]
            console.print(f"{prefix} [red]failed[/] after {seconds:.1f} s (log: {out}/logs/{stage.name}.log)")
            for line in tail:
                console.print(f"    {line}")
            why = f"missing output(s) {missing}" if missing else f"exit {code}"
            raise DextagError(f"stage {stage.name!r} failed ({why}); see {out}/logs/{stage.name}.log")
        console.print(f"{prefix} [green]ok[/] {seconds:6.1f} s  {stage.title}")
    return state


def run(cfg: DemoConfig) -> dict:
    t0 = time.perf_counter()
    state = run_stages(stages(cfg), cfg.out, cfg.skip, cfg.redo)
    report = write_report(cfg.out, state)
    print(f"report: {report} and {report.with_suffix('.html')} ({time.perf_counter() - t0:.0f} s this run)")
    return state


def main(argv: list[str]) -> int:
    cfg = tyro.cli(DemoConfig, args=argv, description=__doc__.splitlines()[0])
    run(cfg)
    return 0

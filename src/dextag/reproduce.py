"""`dextag reproduce --budget cpu|paper`: regenerate every table of the paper into one report.

Stages (each a `dextag` command, resumable across days: finished stages are skipped, and the
experiment runners skip their finished runs):

| table | stage(s) |
|---|---|
| data (§III-A) | synthetic pen (100) and hammer (140) demonstrations, retargeted |
| I  tactile reward ablation | `experiment ablation` on `pen-pickup`, `hammer-pickup` (cpu) or `pen`, `hammer` (paper) |
| III retargeter splits, IV controller | `experiment splits --student` on pen and hammer (each split's teacher distilled) |
| V  OakInk2 scaling | OakInk2-format fixtures (or your real OakInk2 folder) → import → retarget → `experiment scaling` |

Not yet automated here (run by hand, see results/distill_pen_cpu/README.md): Table VI (stage
metrics: `dextag export` + `dextag deploy --robot sim --attempts 3` per reference).

Compute: `cpu` is sized for a 2-core laptop and takes days, not hours (the per-run budget is the
`cpu` preset, ~1 h each, with fewer seeds/splits); `paper` uses the paper's 614 M env steps per policy
(24 h on one L40S each) — about 80 policies, i.e. a GPU cluster via `--ray ADDRESS`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import tyro

from dextag.errors import DextagError
from dextag.pipeline import Stage, run_stages
from dextag.utils.atomic import write_text_atomic

PRESETS = {
    # budget: (per-run preset (`dextag train --preset`), ablation seeds, retargeter splits, ablation tasks, scaling n list, oakink2 per object)
    "cpu": ("cpu", 2, 1, ("pen-pickup", "hammer-pickup"), "1,5,all", (12, 12, 6)),
    "paper": ("paper", 5, 5, ("pen", "hammer"), "1,5,10,all", (93, 98, 13)),
}


@dataclasses.dataclass
class ReproduceConfig:
    budget: str = "cpu"
    """cpu | paper (see the module docstring for the compute each needs)."""
    out: Path = Path("runs/reproduce")
    oakink2: Path | None = None
    """A real OakInk2 folder (anno_preview/, program/, object_preview/); default: generated fixtures."""
    ray: str | None = None
    """Ray cluster address for the experiment runners; default: a local process pool."""
    workers: int = 1
    seed: int = 0
    skip: tuple[str, ...] = ()
    redo: tuple[str, ...] = ()


def stages(cfg: ReproduceConfig) -> list[Stage]:
    run_budget, seeds, splits, ablation_tasks, scaling_n, oak_sizes = PRESETS[cfg.budget]
    o, s = cfg.out, str
    dispatch = ["--workers", s(cfg.workers)] + (["--ray", cfg.ray] if cfg.ray else [])
    out: list[Stage] = []
    for obj, n in (("pen", 100), ("hammer", 140)):
        data, refs = o / "data" / f"{obj}.h5", o / "data" / f"{obj}_refs.h5"
        out.append(Stage(f"synth-{obj}", f"{n} synthetic {obj} demonstrations",
                         ["data", "synth", "--object", obj, "--n", s(n), "--noise", "paper", "--seed", s(cfg.seed),
                          "--out", s(data)], [s(data)]))
        out.append(Stage(f"retarget-{obj}", f"retarget {obj}", ["retarget", s(data), "--out", s(refs)], [s(refs)]))
    for task in ablation_tasks:
        obj = task.split("-")[0]
        out.append(Stage(f"ablation-{task}", f"Table I: reward ablation on {task}",
                         ["experiment", "ablation", "--refs", s(o / "data" / f"{obj}_refs.h5"), "--task", task,
                          "--seeds", s(seeds), "--preset", run_budget, "--out", s(o / f"ablation_{task}"), *dispatch],
                         [s(o / f"ablation_{task}")]))
    for obj in ("pen", "hammer"):
        refs = s(o / "data" / f"{obj}_refs.h5")
        out.append(Stage(f"splits-{obj}", f"Tables III + IV: retargeter and controller splits ({obj})",
                         ["experiment", "splits", "--student", "--refs", refs, "--task", obj, "--splits", s(splits),
                          "--preset", run_budget, "--out", s(o / f"splits_{obj}"), *dispatch], [s(o / f"splits_{obj}")]))
    oak_root = cfg.oakink2 or o / "oakink2_fixtures"
    oak_demos, oak_refs = o / "data" / "oakink2.h5", o / "data" / "oakink2_refs.h5"
    if cfg.oakink2 is None:
        cup, spoon, stick = oak_sizes
        out.append(Stage("oakink2-fixtures", "SYNTHETIC OakInk2-format fixtures (no real OakInk2 here)",
                         ["data", "oakink2-fixtures", s(oak_root), "--cup", s(cup), "--spoon", s(spoon),
                          "--stick", s(stick), "--seed", s(cfg.seed)], [s(oak_root)]))
    out += [
        Stage("oakink2-import", "OakInk2 → Demos", ["data", "import", "--format", "oakink2", "--root", s(oak_root),
              "--categories", "cup,spoon,stick", "--objects", "builtin", "--out", s(oak_demos)], [s(oak_demos)]),
        Stage("oakink2-retarget", "retarget OakInk2", ["retarget", s(oak_demos), "--out", s(oak_refs)], [s(oak_refs)]),
        Stage("scaling", "Table V: OakInk2 scaling vs ManipTrans-style baseline",
              ["experiment", "scaling", "--refs", s(oak_refs), "--objects", "cup,spoon,stick", "--n", scaling_n,
               "--method", "dextag,maniptrans", "--preset", run_budget, "--out", s(o / "scaling"), *dispatch],
              [s(o / "scaling")]),
    ]
    return out


def write_summary(cfg: ReproduceConfig, state: dict) -> Path:
    """One report: the stage table, then every experiment's own report.md in table order."""
    lines = [f"# dextag reproduce ({cfg.budget} budget)", "", "| stage | status | seconds |", "|---|---|---|"]
    lines += [f"| {k} | {v.get('status')} | {v.get('seconds', '')} |" for k, v in state.items()]
    for report in sorted(cfg.out.glob("*/report.md")):
        lines += ["", "---", "", report.read_text().strip()]
    path = cfg.out / "report.md"
    write_text_atomic(path, "\n".join(lines) + "\n")
    return path


def main(argv: list[str]) -> int:
    cfg = tyro.cli(ReproduceConfig, args=argv, description=__doc__.splitlines()[0])
    if cfg.budget not in PRESETS:
        raise DextagError(f"--budget: expected one of {', '.join(PRESETS)}, found {cfg.budget!r}")
    state = run_stages(stages(cfg), cfg.out, cfg.skip, cfg.redo)
    print(f"report: {write_summary(cfg, state)}")
    return 0

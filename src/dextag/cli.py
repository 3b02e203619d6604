"""`dextag <command> …`: a thin dispatcher. Each command lives in its package as `main(argv) -> int`.

Only this module catches `DextagError`: it prints one line per problem and exits 2, never a traceback.
"""

from __future__ import annotations

import os
import sys

from dextag.errors import DextagError
from dextag.utils.lazy import import_command

# command -> (module, help). Modules are imported lazily so `dextag --help` is instant.
COMMANDS: dict[str, tuple[str, str]] = {
    "data": ("dextag.data.cli", "demonstration data: synth, import, calibrate, validate, inspect, plot, qa, plot-layout"),
    "retarget": ("dextag.retarget.cli", "kinematic retargeting: fingertips + wrist -> 27-D robot joint reference"),
    "scene": ("dextag.scene_cli", "robot and scene models: show (offscreen render)"),
    "bench": ("dextag.bench", "benchmarks (sim, env, retarget, ppo): print JSON, append to BENCHMARKS.md"),
    "train": ("dextag.rl.cli_train", "train a tactile-guided teacher policy with PPO"),
    "eval": ("dextag.eval.cli_eval", "evaluate a run: trajectory completion, rewards, videos"),
    "experiment": ("dextag.eval.cli", "the paper's experiments: ablation, splits, scaling"),
    "distill": ("dextag.eval.cli_distill", "DAgger distillation into a tactile-free point-cloud student"),
    "traj": ("dextag.traj.cli", "rule-based object trajectories (pen writing, hammer swings)"),
    "export": ("dextag.deploy.cli_export", "export a policy to ONNX with a manifest"),
    "deploy": ("dextag.deploy.cli", "run a policy on a robot (sim, xArm7 + WUJI hand)"),
    "demo": ("dextag.pipeline", "the whole pipeline on the embedded default, ending in a report"),
    "reproduce": ("dextag.reproduce", "regenerate every table of the paper into one report"),
    "view": ("dextag.viewer.cli", "browser viewer of a dataset, a reference file or an eval run's rollouts"),
}


def _usage() -> str:
    width = max(map(len, COMMANDS))
    lines = ["usage: dextag <command> [options]", "", "commands:"]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, help_) in COMMANDS.items()]
    lines += ["", "`dextag <command> --help` for the options of one command."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    # offscreen rendering (scene pictures, videos) on a machine without a display: EGL unless the user chose
    os.environ.setdefault("MUJOCO_GL", "egl")
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"error: unknown command {name!r}; expected one of: {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    module_name = COMMANDS[name][0]
    # argparse/tyro take their usage line from argv[0]: make it read `dextag <command>`.
    sys.argv = [f"dextag {name}", *rest]
    try:
        module = import_command(module_name, f"command {name!r}")
        code = module.main(rest)
    except DextagError as err:
        for line in str(err).splitlines() or [type(err).__name__]:
            print(f"error: {line}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return int(code or 0)


if __name__ == "__main__":
    sys.exit(main())

"""Run directories of `dextag train` (teacher) and `dextag distill` (student): file names, atomic
weights-only checkpoints and the progress CSV.

RUN/ (teacher, `rl.train`)
  config.json        resolved TrainConfig + the rsl_rl dict + budget (written once, before training)
  progress.csv       one row per PPO iteration (the learning curve), appended
  checkpoints/model_<iterations>.pt   periodic + final (the newest `KEEP` kept); `last.pt` is always the newest
  events.out.tfevents.*              TensorBoard (rsl_rl's logger)
  git/               code state (rsl_rl's logger)
RUN/ (student, `rl.dagger`)
  distill_config.json                 the DistillConfig (written once, before the first iteration)
  progress.csv                        one row per DAgger iteration, appended
  checkpoints/student_<iterations>.pt every `save_every_it` + final (all kept); `last.pt` is always the newest
"""

from __future__ import annotations

import csv
from pathlib import Path

import torch

from dextag.errors import DextagError
from dextag.utils.atomic import atomic_path
from dextag.utils.io_guard import check_output

CONFIG_FILE = "config.json"
DISTILL_CONFIG_FILE = "distill_config.json"
PROGRESS_FILE = "progress.csv"
CHECKPOINT_DIR = "checkpoints"
LAST = "last.pt"
KEEP = 3  # periodic teacher checkpoints kept besides last.pt (the paper model's are ~45 MB each)
TEACHER_KEYS = ("actor_state_dict", "critic_state_dict", "optimizer_state_dict", "iterations", "env_steps")
STUDENT_KEYS = ("student_state_dict", "iterations", "env_steps")


def checkpoint_dir(run: Path) -> Path:
    return Path(run) / CHECKPOINT_DIR


def save_checkpoint(run: Path, state: dict, iterations: int, keep: int | None = KEEP, prefix: str = "model",
                    periodic: bool = True) -> Path:
    """Write `<prefix>_<iterations>.pt` and `last.pt` atomically (never a half-written file); returns the former
    (`periodic=False`: only `last.pt`, e.g. the untrained weights a new run saves at once, and returns it).

    Older `<prefix>_*.pt` beyond the newest `keep` are removed (`keep=None`: all are kept).
    """
    folder = checkpoint_dir(run)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{prefix}_{iterations:06d}.pt" if periodic else folder / LAST
    for target in dict.fromkeys((path, folder / LAST)):
        with atomic_path(target) as tmp:
            torch.save(state, tmp)
    if keep is not None:
        for old in sorted(folder.glob(f"{prefix}_*.pt"))[:-keep]:
            old.unlink()
    return path


def has_checkpoint(run: Path) -> bool:
    return (checkpoint_dir(run) / LAST).is_file()


def check_run_folder(run: Path) -> None:
    """`run` can hold a new training: not a file, in a writable folder, and no trained run in it (a folder whose
    run died before its first checkpoint is reused: nothing in it is worth keeping)."""
    check_output(run, folder=True)
    if (Path(run) / CONFIG_FILE).exists() and has_checkpoint(run):
        raise DextagError(f"{run}: a run already exists here; use --resume {run} or another --out")


def load_checkpoint(path: Path, map_location: str = "cpu", keys: tuple[str, ...] = TEACHER_KEYS,
                    what: str = "a checkpoint written by `dextag train`") -> dict:
    """Load a checkpoint (a file, or a run directory: its `last.pt`) with `weights_only=True` (tensors and plain
    containers only; no code runs) and check it holds `keys`."""
    path = Path(path)
    if path.is_dir():
        path = checkpoint_dir(path) / LAST
    if not path.is_file():
        raise DextagError(f"{path}: expected {what}, found no file")
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as err:  # corrupt file or disallowed pickle content
        raise DextagError(f"{path}: expected a weights-only checkpoint, found {type(err).__name__}: "
                          f"{str(err).splitlines()[0] if str(err) else ''}") from None
    for key in keys:
        if key not in state:
            raise DextagError(f"{path}: expected checkpoint key {key!r}, found keys {sorted(state)}")
    return state


def load_student_checkpoint(path: Path) -> dict:
    """A `dextag distill` checkpoint (file or run directory), on the CPU."""
    return load_checkpoint(path, keys=STUDENT_KEYS, what="a student checkpoint written by `dextag distill`")


def append_progress(run: Path, row: dict, fields: tuple[str, ...] | None = None) -> None:
    """Append one row to RUN/progress.csv (header first when the file is new); `fields`: the columns (default
    the row's keys)."""
    path = Path(run) / PROGRESS_FILE
    new = not path.exists()
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(fields or row))
        if new:
            writer.writeheader()
        writer.writerow(row)


def truncate_progress(run: Path, iterations: int, fields: tuple[str, ...] | None = None) -> None:
    """Drop progress rows newer than `iterations` (the restored checkpoint's; a hard kill can leave some).
    `fields`: the header to write (default the file's)."""
    path = Path(run) / PROGRESS_FILE
    if not path.exists():
        return
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        rows = [r for r in reader if int(r["iteration"]) <= iterations]
        fields = fields or reader.fieldnames
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        if fields:
            writer = csv.DictWriter(f, fieldnames=list(fields))
            writer.writeheader()
            writer.writerows(rows)

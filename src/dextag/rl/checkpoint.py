"""Run-directory layout and atomic, weights-only checkpoints.

RUN/
  config.json        resolved TrainConfig + the rsl_rl dict + budget (written once, before training)
  progress.csv       one row per PPO iteration (the learning curve), appended
  checkpoints/model_<iterations>.pt   periodic + final; `last.pt` is always the newest
  events.out.tfevents.*              TensorBoard (rsl_rl's logger)
  git/               code state (rsl_rl's logger)
"""

from __future__ import annotations

from pathlib import Path

import torch

from dextag.errors import DextagError
from dextag.utils.atomic import atomic_path

CONFIG_FILE = "config.json"
PROGRESS_FILE = "progress.csv"
CHECKPOINT_DIR = "checkpoints"
LAST = "last.pt"


def checkpoint_dir(run: Path) -> Path:
    return Path(run) / CHECKPOINT_DIR


KEEP = 3  # periodic checkpoints kept besides last.pt (the paper model's are ~45 MB each)


def save_checkpoint(run: Path, state: dict, iterations: int, keep: int = KEEP) -> Path:
    """Write `model_<iterations>.pt` and `last.pt` atomically (never a half-written file); returns the former.

    Older `model_*.pt` beyond the newest `keep` are removed.
    """
    folder = checkpoint_dir(run)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"model_{iterations:06d}.pt"
    for target in (path, folder / LAST):
        with atomic_path(target) as tmp:
            torch.save(state, tmp)
    for old in sorted(folder.glob("model_*.pt"))[:-keep]:
        old.unlink()
    return path


def load_checkpoint(path: Path, map_location: str = "cpu") -> dict:
    """Load a checkpoint with `weights_only=True` (tensors and plain containers only; no code runs)."""
    path = Path(path)
    if path.is_dir():
        path = checkpoint_dir(path) / LAST
    if not path.is_file():
        raise DextagError(f"{path}: expected a checkpoint written by `dextag train`, found no file")
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as err:  # corrupt file or disallowed pickle content
        raise DextagError(f"{path}: expected a weights-only checkpoint, found {type(err).__name__}: "
                          f"{str(err).splitlines()[0] if str(err) else ''}") from None
    for key in ("actor_state_dict", "critic_state_dict", "optimizer_state_dict", "iterations", "env_steps"):
        if key not in state:
            raise DextagError(f"{path}: expected checkpoint key {key!r}, found keys {sorted(state)}")
    return state

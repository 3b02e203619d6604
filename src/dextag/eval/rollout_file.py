"""Rollout files: what `dextag eval` keeps of each episode so `dextag view RUN` plays it back without simulating.

`RolloutRecorder(env, count)` is an `eval.rollout` step hook for the first `count` references: per control
step the simulated qpos (arm 7, hand 20, object 7), the reference frame compared (its joints, object pose and
fingertips), both tactile maps and the unweighted reward terms. `.write(folder, ids, ended_by)` writes one
`<ref id>.npz` per episode (atomic, maps float16, compressed: mostly zeros); `read_rollout(path)` reads one
back without pickle. A step that ends an episode is not kept: the env has already reset that world.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import torch

from dextag.constants import CONTROL_DT, TACTILE_COLS, TACTILE_ROWS
from dextag.errors import DextagError
from dextag.utils.atomic import atomic_path

ROLLOUT_DIR = "rollouts"  # RUN/eval/rollouts/<split>/<ref id>.npz
FORMAT = "dextag-rollout/1"
TERM_PREFIX = "term/"
MAX_BYTES = 1 << 30  # a rollout file larger than this is not one `dextag eval` wrote
ARRAYS = {"frame": (), "qpos": (34,), "ref_joint_pos": (27,), "ref_object": (7,), "sim_tips": (5, 3),
          "ref_tips": (5, 3), "sim_map": (TACTILE_ROWS, TACTILE_COLS), "ref_map": (TACTILE_ROWS, TACTILE_COLS)}


class RolloutRecorder:
    """Collects the steps of the envs `0..count-1` (env i tracks reference i in eval mode) while they run."""

    def __init__(self, env, count: int):
        self.envs = torch.arange(min(count, env.refs.num_refs))
        self.steps: list[dict[str, np.ndarray]] = []  # per step: {name: (len(envs), ...)} + "alive"

    def __call__(self, env, active: torch.Tensor) -> None:
        i = self.envs
        ref = env.refs.frame(env.ref_idx[i], env.t[i], names=("joint_pos", "object_pos", "object_quat", "tactile",
                                                               "wrist_pos", "wrist_quat", "fingertip_local"))
        s = env.state
        step = {"alive": active[i].cpu().numpy(), "frame": env.t[i], "qpos": s.qpos[i],
                "ref_joint_pos": ref["joint_pos"], "ref_object": torch.cat([ref["object_pos"], ref["object_quat"]], -1),
                "sim_tips": s.fingertip_pos[i],
                "ref_tips": env.refs.fingertip_world(ref["wrist_pos"], ref["wrist_quat"], ref["fingertip_local"]),
                "sim_map": env.tactile_map[i].reshape(-1, TACTILE_ROWS, TACTILE_COLS).half(),
                "ref_map": ref["tactile"].reshape(-1, TACTILE_ROWS, TACTILE_COLS).half(),
                **{TERM_PREFIX + k: v[i] for k, v in env.last_reward_terms.items()}}
        self.steps.append({k: v if isinstance(v, np.ndarray) else v.cpu().numpy() for k, v in step.items()})

    def write(self, folder: Path, ids: list[str], ended_by: list[str], object_name: str) -> list[Path]:
        out = []
        for j in range(len(self.envs)):
            rows = [s for s in self.steps if s["alive"][j]]
            if not rows:
                continue
            arrays = {k: np.stack([s[k][j] for s in rows]) for k in rows[0] if k != "alive"}
            meta = {"format": FORMAT, "ref_id": ids[j], "object": object_name, "ended_by": ended_by[j],
                    "dt": CONTROL_DT}
            path = Path(folder) / f"{ids[j]}.npz"
            with atomic_path(path) as tmp, open(tmp, "wb") as f:
                np.savez_compressed(f, **arrays, **{k: np.asarray(v) for k, v in meta.items()})
            out.append(path)
        return out


def read_rollout(path: Path) -> dict:
    """{name: array} of one rollout file, plus the str/float metadata; one-line errors for anything else."""
    path = Path(path)
    if not path.is_file() or path.stat().st_size > MAX_BYTES:
        raise DextagError(f"{path}: expected a rollout file of `dextag eval` (≤ {MAX_BYTES >> 20} MiB), found "
                          f"{'none' if not path.is_file() else f'{path.stat().st_size >> 20} MiB'}")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise DextagError(f"{path}: expected a rollout .npz of `dextag eval`, found unreadable data "
                          f"({type(err).__name__})") from None
    if str(data.get("format", "")) != FORMAT:
        raise DextagError(f"{path}:format: expected {FORMAT!r}, found {str(data.get('format')) or 'none'!r}")
    n = len(data.get("frame", ()))
    for name, shape in ARRAYS.items():
        if name not in data or data[name].shape != (n, *shape):
            found = data[name].shape if name in data else "none"
            raise DextagError(f"{path}:{name}: expected shape {(n, *shape)}, found {found}")
    for k in ("ref_id", "object", "ended_by", "dt", *(k for k in data if k.startswith(TERM_PREFIX))):
        if k not in data or data[k].shape != ((n,) if k.startswith(TERM_PREFIX) else ()):
            raise DextagError(f"{path}:{k}: expected {'(' + str(n) + ',)' if k.startswith(TERM_PREFIX) else 'a scalar'}, "
                              f"found {data[k].shape if k in data else 'none'}")
    for k in ("ref_id", "object", "ended_by"):
        data[k] = str(data[k])
    data["dt"] = float(data["dt"])
    return data

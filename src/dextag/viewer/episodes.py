"""What the viewer plays: the three inputs of `dextag view` as `Episode`s (arrays per frame, nothing simulated).

- a dataset demo: the human wrist and fingertips, the object at its recorded pose, the raw and calibrated glove
  maps, per-finger tactile vs geometric gates on the timeline, the phase, the QA flags;
- a reference (a retargeted demo): the robot at the retargeted joints over the human fingertips, the robot
  fingertips joined to their targets, the residual per fingertip on the timeline;
- a rollout saved by `dextag eval` (`eval.rollout_file`): the simulated robot and object, the reference as a
  ghost, simulated vs reference maps, the reward terms on the timeline and the termination that ended it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from dextag.assets.objects import get_object
from dextag.assets.wuji_constants import FINGERTIP_SITES
from dextag.data.demo import FINGER_NAMES, PHASES
from dextag.data.qa import demo_stats, flags
from dextag.data.store import open_dataset
from dextag.envs.reference import robot_fingertips, robot_wrist_pos
from dextag.errors import DextagError
from dextag.eval.rollout_file import ROLLOUT_DIR, TERM_PREFIX, read_rollout
from dextag.geometry import transform_points
from dextag.viewer.bodies import scene_model, site_positions

HUMAN, ROBOT, SIM, REF = (70, 130, 240), (240, 150, 40), (230, 60, 60), (60, 200, 90)


@dataclass
class Episode:
    title: str
    object: str  # a catalogue name or a mesh path (`assets.scene.build_scene`)
    fps: float
    qpos: np.ndarray  # (T,34) scene qpos: arm 7, hand 20, object pos + wxyz
    robot: bool  # False: a human demonstration, only the object is drawn
    ghost: np.ndarray | None = None  # (T,34) the reference, drawn translucent
    points: dict[str, tuple[np.ndarray, tuple]] = field(default_factory=dict)  # name -> ((T,K,3) world, rgb)
    lines: dict[str, tuple[np.ndarray, tuple]] = field(default_factory=dict)  # name -> ((T,K,2,3), rgb)
    wrist: np.ndarray | None = None  # (T,7) the human wrist frame, pos + wxyz
    maps: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (T,24,32)
    timeline: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (T,)
    labels: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (T,) shown for the current frame
    notes: str = ""  # markdown: QA flags, the termination

    @property
    def frames(self) -> int:
        return len(self.qpos)


def _world(pos, quat, local) -> np.ndarray:
    t = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float64)  # noqa: E731
    return transform_points(t(pos), t(quat), t(local)).numpy()


def _object_name(catalogue: dict, name: str) -> str:
    spec = catalogue.get(name, {})
    return str(spec["path"]) if spec.get("kind") == "mesh" else name


def demo_episode(demo, catalogue: dict) -> Episode:
    """A dataset demo (human hand + object), or with retargeted joints a reference (robot + targets)."""
    obj = _object_name(catalogue, demo.object)
    T = demo.num_frames
    model = scene_model(obj)
    qpos = np.repeat(model.key_qpos[:1], T, 0)  # the robot at `home` (drawn only for a reference)
    qpos[:, 27:30], qpos[:, 30:34] = demo.object_pos, demo.object_quat
    human = _world(demo.wrist_pos, demo.wrist_quat, demo.fingertip_pos)
    phase = demo.phase if demo.phase is not None else np.zeros(T, np.int8)
    ep = Episode(demo.demo_id, obj, demo.fps, qpos, robot=demo.is_reference,
                 labels={"phase": np.array(PHASES)[phase]})
    ep.points["human fingertips"] = (human, HUMAN)
    ep.wrist = np.concatenate([demo.wrist_pos, demo.wrist_quat], -1)
    ep.lines["human hand"] = (np.stack([np.repeat(demo.wrist_pos[:, None], 5, 1), human], 2), HUMAN)
    if demo.tactile is not None:
        if demo.tactile_raw is not None:
            ep.maps["raw"] = np.nan_to_num(demo.tactile_raw)
        ep.maps["calibrated"] = demo.tactile
    stats = demo_stats(demo, get_object(obj).parts)
    if not demo.is_reference:
        for i, f in enumerate(FINGER_NAMES):  # finger i's gates on a row of its own: tactile solid, geometric dashed
            if stats["gates"]["tactile"] is not None:
                ep.timeline[f"{f} tactile"] = 4 - i + 0.6 * stats["gates"]["tactile"][:, i]
            ep.timeline[f"{f} geometric"] = 4 - i + 0.3 + 0.6 * stats["gates"]["geom"][:, i]
        for kind in ("tactile", "geom"):
            if stats["gates"][kind] is not None:
                ep.labels[f"{kind} gates"] = np.array([" ".join(f[0].upper() if g else "·" for f, g in zip(FINGER_NAMES, row))
                                                       for row in stats["gates"][kind]])
    else:
        ep.qpos[:, :7], ep.qpos[:, 7:27] = demo.arm_qpos, demo.hand_qpos
        target = _world(robot_wrist_pos(demo), demo.wrist_quat, robot_fingertips(demo))
        tips = site_positions(model, ep.qpos, FINGERTIP_SITES)
        ep.points["robot fingertip targets"] = (target, ROBOT)
        ep.lines["residual"] = (np.stack([tips, target], 2), ROBOT)
        residual = np.asarray(demo.extras.get("retarget_tip_residual", np.linalg.norm(tips - target, axis=-1)))
        for i, f in enumerate(FINGER_NAMES):
            ep.timeline[f"{f} residual (mm)"] = 1000 * residual[:, i]
        ep.labels["residual (mm)"] = np.array([" ".join(f"{1000 * r:.1f}" for r in row) for row in residual])
    problems = flags(stats, None)
    ep.notes = "**QA flags:** " + ("; ".join(problems) if problems else "none")
    return ep


def rollout_episode(path: Path) -> Episode:
    """A rollout file of `dextag eval`: the simulated scene with the reference as a ghost."""
    r = read_rollout(path)
    ghost = np.concatenate([r["ref_joint_pos"], r["ref_object"]], -1)
    ep = Episode(f"{path.parent.name}/{r['ref_id']}", r["object"], 1.0 / r["dt"], r["qpos"].astype(np.float64),
                 robot=True, ghost=ghost.astype(np.float64))
    ep.points["simulated fingertips"] = (r["sim_tips"], SIM)
    ep.points["reference fingertips"] = (r["ref_tips"], REF)
    ep.maps["simulated"], ep.maps["reference"] = r["sim_map"].astype(np.float32), r["ref_map"].astype(np.float32)
    terms = {k[len(TERM_PREFIX):]: v for k, v in r.items() if k.startswith(TERM_PREFIX)}
    ep.timeline = dict(terms)
    ep.labels["reference frame"] = r["frame"]
    ep.labels.update({k: np.char.mod("%.3f", v) for k, v in terms.items()})
    ep.notes = f"**ended by:** {r['ended_by']} after {ep.frames + (r['ended_by'] != 'end')} control steps"
    return ep


class Source:
    """The episodes of one input: `ids`, `load(id) -> Episode`, `kind` (dataset | reference | run)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        if self.path.is_dir():
            folder = self.path / "eval" / ROLLOUT_DIR
            self.files = {f"{p.parent.name}/{p.stem}": p for p in sorted(folder.glob("*/*.npz"))}
            if not self.files:
                raise DextagError(f"{self.path}: expected rollouts saved by `dextag eval {self.path}` under "
                                  f"{folder}/<split>/*.npz, found none (rerun `dextag eval`)")
            self.kind, self.ids = "run", list(self.files)
            return
        self.dataset = open_dataset(self.path)
        if len(self.dataset) == 0:
            raise DextagError(f"{self.path}: expected at least one demo, found none")
        self.ids = list(self.dataset.demo_ids)
        first = self.dataset.load(self.ids[0])
        self.kind = "reference" if first.is_reference else "dataset"

    def load(self, episode_id: str) -> Episode:
        if self.kind == "run":
            return rollout_episode(self.files[episode_id])
        return demo_episode(self.dataset.load(episode_id), self.dataset.catalogue)

"""ReferenceSet: the retargeted demos of one object as padded tensors, and frame/window look-ups.

A reference is a `Demo` with both `arm_qpos` and `hand_qpos`. Demos recorded at another rate than the
control rate are resampled (linear for positions and joints, slerp for quaternions, nearest frame for
tactile maps). Padding beyond a reference's length repeats its last frame, so look-ups past the end read
the final pose (the future window of the last frames).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Sequence

import numpy as np
import torch

from dextag.assets.objects import get_object
from dextag.constants import CONTROL_DT, N_FINGERS, TACTILE_PIXELS
from dextag.data.demo import PHASES
from dextag.data.store import open_dataset
from dextag.errors import DextagError
from dextag.geometry import inverse_transform_points
from dextag.geometry import inverse_transform_points as inv
from dextag.geometry import quat_slerp, transform_points
from dextag.retarget.table_check import ARM_TABLE_KEY
from dextag.tactile.sdf import object_sdf

Tensor = torch.Tensor
PICKUP_PHASES = ("approach", "pickup")  # the pickup segment of a demo (synth: close the grasp, then lift)


@dataclass
class ReferenceSet:
    """M references padded to Tmax frames at the control rate. World frame, m, wxyz."""

    ids: list[str]
    object: str
    lengths: Tensor  # (M,) long, frames
    joint_pos: Tensor  # (M,Tmax,27) rad: arm 7 then hand 20
    wrist_pos: Tensor  # (M,Tmax,3) m, world (robot palm frame `right_palm_link`)
    wrist_quat: Tensor  # (M,Tmax,4) wxyz, world
    fingertip_local: Tensor  # (M,Tmax,5,3) m, wrist frame, thumb -> little (retargeted tips, see robot_fingertips)
    object_pos: Tensor  # (M,Tmax,3) m, world
    object_quat: Tensor  # (M,Tmax,4) wxyz, world
    tactile: Tensor  # (M,Tmax,768) float32 background-corrected reference map (zeros where absent)
    has_tactile: Tensor  # (M,) bool
    fingertip_dist: Tensor | None = None  # (M,Tmax,5) m, human (mocap) fingertip-object signed distance
    start_ok: Tensor | None = None  # (M,Tmax) bool, frames fit for a training start (retarget reachable)
    start_hand_pos: Tensor | None = None  # (M,Tmax,20) rad: the hand where a start is placed (`start_hand_qpos`)
    phase: Tensor | None = None  # (M,Tmax) long index into `dextag.data.demo.PHASES` (0 "unknown" where absent)

    FRAME_FIELDS = ("joint_pos", "wrist_pos", "wrist_quat", "fingertip_local", "object_pos", "object_quat",
                    "tactile", "fingertip_dist", "phase")

    @property
    def num_refs(self) -> int:
        return len(self.ids)

    @property
    def max_len(self) -> int:
        return int(self.joint_pos.shape[1])

    @property
    def device(self) -> torch.device:
        return self.joint_pos.device

    def to(self, device) -> "ReferenceSet":
        kw = {f.name: (getattr(self, f.name).to(device) if isinstance(getattr(self, f.name), Tensor)
                       else getattr(self, f.name)) for f in fields(self)}
        return ReferenceSet(**kw)

    def frame(self, ref: Tensor, t: Tensor, names: Sequence[str] | None = None) -> dict[str, Tensor]:
        """Frame `t` (N,) of references `ref` (N,); t is clamped to each reference's last frame.

        Returns {field: (N, ...)} for `names` (default FRAME_FIELDS; fingertip_dist only when present).
        """
        t = torch.minimum(t, self.lengths[ref] - 1).clamp_min(0)
        names = self.FRAME_FIELDS if names is None else names
        return {name: getattr(self, name)[ref, t] for name in names if getattr(self, name) is not None}

    def leading_phases(self, names: Sequence[str]) -> Tensor:
        """(M,) lengths cut at each reference's first frame of a phase after `names` (e.g. approach + pickup:
        a pickup task), from the phase labels the references carry; at least 2 frames each."""
        keep = [PHASES.index(n) for n in names]
        labelled = torch.zeros(self.num_refs, dtype=torch.bool) if self.phase is None else (self.phase > 0).any(dim=1)
        if not bool(labelled.all()):
            bad = self.ids[int((~labelled).nonzero()[0])]
            raise DextagError(f"references:{bad}: expected phase labels to cut at phases {', '.join(names)}, found none")
        frames = torch.arange(self.max_len, device=self.device)
        later = (self.phase > max(keep)) & ~torch.isin(self.phase, torch.as_tensor(keep, device=self.device)) \
            & (frames[None] < self.lengths[:, None])
        first_later = torch.where(later.any(dim=1), later.float().argmax(dim=1), self.lengths)
        if bool((first_later < 2).any()):
            bad = self.ids[int((first_later < 2).nonzero()[0])]
            raise DextagError(f"references:{bad}: expected {'/'.join(names)} frames before the next phase, found none")
        return torch.minimum(first_later, self.lengths)

    POSE_FIELDS = ("joint_pos", "wrist_pos", "wrist_quat", "fingertip_local", "object_pos", "object_quat")

    def window(self, ref: Tensor, t: Tensor, offsets: Tensor, names: Sequence[str] = POSE_FIELDS) -> dict[str, Tensor]:
        """Frames t + offsets (N,K) of references `ref` (N,), clamped to the last frame. {field: (N,K,...)}.

        `names`: the fields to gather (default: the poses and joints, not the 768-pixel maps).
        """
        tt = t[:, None] + offsets[None, :].to(t)
        tt = torch.minimum(tt, (self.lengths[ref] - 1)[:, None]).clamp_min(0)
        r = ref[:, None].expand_as(tt)
        return {name: getattr(self, name)[r, tt] for name in names if getattr(self, name) is not None}

    @staticmethod
    def fingertip_world(wrist_pos: Tensor, wrist_quat: Tensor, fingertip_local: Tensor) -> Tensor:
        """World fingertips (..., 5, 3) from the wrist pose (..., 3), (..., 4) and wrist-frame tips (..., 5, 3)."""
        return transform_points(wrist_pos, wrist_quat, fingertip_local)

    # --- construction ----------------------------------------------------------------------------

    @classmethod
    def hold(cls, state, object: str, length: int, tactile: Tensor | None = None, object_parts=None,
             ids: Sequence[str] | None = None) -> "ReferenceSet":
        """References that hold the poses of sim `state` rows (a `SimState`) for `length` frames.

        A fixture for tests and benchmarks (no demo files needed): one reference per state row.
        """
        m = state.qpos.shape[0]
        rep = lambda x: x.detach().float()[:, None].expand((m, length) + tuple(x.shape[1:])).clone()
        tips_local = inv(state.wrist_pos, state.wrist_quat, state.fingertip_pos)
        tac = torch.zeros(m, TACTILE_PIXELS) if tactile is None else tactile.reshape(m, TACTILE_PIXELS)
        refs = cls(ids=list(ids or [f"hold_{i}" for i in range(m)]), object=object,
                   lengths=torch.full((m,), length, dtype=torch.long), joint_pos=rep(state.qpos[:, :27]),
                   wrist_pos=rep(state.wrist_pos), wrist_quat=rep(state.wrist_quat), fingertip_local=rep(tips_local),
                   object_pos=rep(state.object_pos), object_quat=rep(state.object_quat), tactile=rep(tac),
                   has_tactile=torch.full((m,), tactile is not None))
        if object_parts is not None:
            refs.fingertip_dist = reference_fingertip_dist(refs, object_parts)
        return refs

    @classmethod
    def from_demos(cls, demos: Sequence, object_parts=None, control_dt: float = CONTROL_DT, device="cpu",
                   source: str = "demos") -> "ReferenceSet":
        """Pad the references among `demos` (each needs arm_qpos and hand_qpos) into one set.

        object_parts: the object's `Part`s (for the reference fingertip-object distance used by the
        geometry-gated variant); None leaves `fingertip_dist` unset.
        """
        demos = list(demos)
        if not demos:
            raise DextagError(f"{source}: expected at least one reference demo, found none")
        objects = sorted({d.object for d in demos})
        if len(objects) != 1:
            raise DextagError(f"{source}: expected the demos of one object, found {', '.join(objects)}")
        for d in demos:
            if d.arm_qpos is None or d.hand_qpos is None:
                raise DextagError(f"{source}:{d.demo_id}: expected a retargeted demo (arm_qpos and hand_qpos), "
                                  f"found {'no arm_qpos' if d.arm_qpos is None else 'no hand_qpos'}; run `dextag retarget`")
        per = [_demo_tensors(d, control_dt) for d in demos]
        lengths = torch.tensor([p["joint_pos"].shape[0] for p in per], dtype=torch.long)
        tmax = int(lengths.max())
        stacked = {k: torch.stack([_pad(p[k], tmax) for p in per]).to(device) for k in per[0]}
        human_tips, human_wrist = stacked.pop("fingertip_human"), stacked.pop("wrist_human")
        stacked["start_ok"] = stacked.pop("start_ok") > 0.5
        stacked["phase"] = stacked.pop("phase").round().long()
        refs = cls(ids=[d.demo_id for d in demos], object=objects[0], lengths=lengths.to(device),
                   has_tactile=torch.tensor([d.tactile is not None for d in demos], device=device), **stacked)
        if object_parts is not None:  # ManipTrans' label: the motion-capture (human) tips, not the scaled ones
            refs.fingertip_dist = reference_fingertip_dist(refs, object_parts, human_tips, human_wrist)
        return refs

    @classmethod
    def from_file(cls, path, ids: Sequence[str] | None = None, device="cpu", with_object_parts: bool = True,
                  control_dt: float = CONTROL_DT) -> "ReferenceSet":
        """Load the references of an HDF5 dataset (`dextag.data.store`), optionally only `ids`."""
        ds = open_dataset(path)
        wanted = list(ds.demo_ids) if ids is None else list(ids)
        missing = [i for i in wanted if i not in set(ds.demo_ids)]
        if missing:
            raise DextagError(f"{path}:ids: expected demo ids of the dataset, found unknown {', '.join(missing[:5])}")
        demos = [ds.load(i) for i in wanted]
        if ids is None:
            demos = [d for d in demos if d.arm_qpos is not None and d.hand_qpos is not None]
            if not demos:
                raise DextagError(f"{path}: expected retargeted demos (arm_qpos and hand_qpos), found none of "
                                  f"{len(wanted)}; run `dextag retarget` first")
        parts = None
        if with_object_parts and demos:
            try:
                parts = get_object(demos[0].object).parts
            except Exception:  # unknown object name: no geometric gates, reported when geom_gated is used
                parts = None
        return cls.from_demos(demos, object_parts=parts, control_dt=control_dt, device=device, source=str(path))


def _pad(x: Tensor, tmax: int) -> Tensor:
    if x.shape[0] == tmax:
        return x
    return torch.cat([x, x[-1:].expand((tmax - x.shape[0],) + x.shape[1:])], dim=0)


def _resample_index(t_src: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Target times at `dt` over the source span: (lo index, hi index, fraction) per target frame."""
    n = int(np.floor((t_src[-1] - t_src[0]) / dt + 1e-6)) + 1
    tq = t_src[0] + dt * np.arange(n)
    hi = np.clip(np.searchsorted(t_src, tq, side="right"), 1, len(t_src) - 1)
    lo = hi - 1
    span = np.maximum(t_src[hi] - t_src[lo], 1e-12)
    frac = np.clip((tq - t_src[lo]) / span, 0.0, 1.0)
    if len(t_src) == 1:
        return np.zeros(1, int), np.zeros(1, int), np.zeros(1)
    return lo, hi, frac


RETARGET_TIP_KEY = "retarget_tip_target"  # extras written by `dextag retarget`


def robot_fingertips(d) -> np.ndarray:
    """(T,5,3) m wrist frame: the fingertip targets the robot hand was retargeted to.

    `dextag retarget` scales the human fingertips by the robot/human hand-size ratio and stores them as
    `extras["retarget_tip_target"]`; the env tracks those (the human tips differ by the hand size, 2-5 cm
    on the synthetic demonstrators). Without them the demo's own fingertips are used.
    """
    tips = d.extras.get(RETARGET_TIP_KEY) if d.extras else None
    return d.fingertip_pos if tips is None else tips


RETARGET_WRIST_KEY = "retarget_wrist_pos"  # extras written by `dextag retarget`
RETARGET_START_HAND_KEY = "retarget_start_hand_qpos"  # extras written by `dextag retarget`


def start_hand_qpos(d) -> np.ndarray:
    """(T,20) rad: the hand posture a simulation started at each frame is placed in: the retarget's unsqueezed
    contact posture (the fingers on the object's surface, not the servo targets inside it); else hand_qpos."""
    q = d.extras.get(RETARGET_START_HAND_KEY) if d.extras else None
    return d.hand_qpos if q is None else q


def robot_wrist_pos(d) -> np.ndarray:
    """(T,3) m world: the palm position the arm was retargeted to (`dextag retarget` moves the demo's wrist so
    the scaled robot hand closes at the human grasp centre); without it the demo's wrist."""
    pos = d.extras.get(RETARGET_WRIST_KEY) if d.extras else None
    return d.wrist_pos if pos is None else pos


UNREACHABLE_KEY = "arm_unreachable"  # extras written by `dextag retarget`: (T,) 1 where the palm misses the wrist


def start_frames_ok(d) -> np.ndarray:
    """(T,) bool: frames where the retargeted arm reaches the wrist pose without touching the table (training
    starts only there; a start in the table is an `arm_contact` termination at once)."""
    ok = np.ones(d.num_frames, bool)
    for key in (UNREACHABLE_KEY, ARM_TABLE_KEY):
        bad = d.extras.get(key) if d.extras else None
        if bad is not None:
            ok &= ~np.asarray(bad).astype(bool)
    return ok


def _demo_tensors(d, control_dt: float) -> dict[str, Tensor]:
    """One demo's fields at the control rate as float32 tensors."""
    f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)
    T = d.num_frames
    raw = {
        "joint_pos": f32(np.concatenate([d.arm_qpos, d.hand_qpos], axis=-1)),
        "wrist_pos": f32(robot_wrist_pos(d)),
        "wrist_quat": f32(d.wrist_quat),
        "fingertip_local": f32(robot_fingertips(d)),
        "fingertip_human": f32(d.fingertip_pos),
        "wrist_human": f32(d.wrist_pos),
        "start_ok": f32(start_frames_ok(d)),
        "start_hand_pos": f32(start_hand_qpos(d)),
        "object_pos": f32(d.object_pos),
        "object_quat": f32(d.object_quat),
        "tactile": f32(d.tactile.reshape(T, TACTILE_PIXELS)) if d.tactile is not None
        else torch.zeros(T, TACTILE_PIXELS),
        "phase": f32(np.zeros(T) if d.phase is None else d.phase),
    }
    if abs(1.0 / d.fps - control_dt) < 1e-9 or T == 1:
        return raw
    lo, hi, frac = _resample_index(np.asarray(d.t, dtype=np.float64), control_dt)
    lo, hi = torch.as_tensor(lo), torch.as_tensor(hi)
    w = torch.as_tensor(frac, dtype=torch.float32)
    out = {}
    for k, v in raw.items():
        if k in ("wrist_quat", "object_quat"):
            out[k] = quat_slerp(v[lo], v[hi], w)
        elif k in ("tactile", "start_ok", "phase"):  # nearest frame
            out[k] = v[torch.where(w < 0.5, lo, hi)]
        else:
            ww = w.reshape((-1,) + (1,) * (v.dim() - 1))
            out[k] = v[lo] * (1 - ww) + v[hi] * ww
    return out


def reference_fingertip_dist(refs: ReferenceSet, parts, fingertip_local: Tensor | None = None,
                             wrist_pos: Tensor | None = None) -> Tensor:
    """Signed distance (M,Tmax,5) m from reference fingertips to the reference object's surface.

    fingertip_local (M,Tmax,5,3) wrist frame, default `refs.fingertip_local`; wrist_pos (M,Tmax,3) the frame's
    origin, default `refs.wrist_pos` (the human tips go with the human wrist, not the retargeted palm).
    """
    local_tips = refs.fingertip_local if fingertip_local is None else fingertip_local
    origin = refs.wrist_pos if wrist_pos is None else wrist_pos
    tips = ReferenceSet.fingertip_world(origin, refs.wrist_quat, local_tips)  # (M,T,5,3)
    local = inverse_transform_points(refs.object_pos, refs.object_quat, tips)
    M, T = tips.shape[:2]
    return object_sdf(parts, local.reshape(M * T * N_FINGERS, 3)).reshape(M, T, N_FINGERS)

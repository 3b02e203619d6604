"""Kinematic retargeting of a demo to the robot: fingertips -> 20 WUJI joints, wrist pose -> 7 xArm7 joints.

Hand: the demo's fingertip positions (wrist frame) are scaled by the robot/human hand-size ratio (estimated
per demo from the extended hand: the 95th percentile of the middle fingertip's distance from the wrist),
then solved by batched damped least squares (`kinematics.ik.solve_hand`, pinch-preserving thumb-finger
terms) in two passes: pass 1 from the mid posture, pass 2 warm-started from pass 1 and pulled toward its
moving average (temporal smoothness). Contact-aware steps, driven by per-fingertip contact gates, because a
scaled hand that copies the human's tip positions about the wrist closes above a thin object and holds nothing.
The gates come from `RetargetConfig.gate_source`: `glove` (`tactile.maps.fingertip_gates` of the
background-corrected map), `geometry` (the demo's fingertip within `GEOM_GATE_DISTANCE` of the estimated object
surface: no tactile information, the same label as the `geom_gated` variant):
- grasp-centred scaling: the robot palm moves by (1 - scale) x the grasp centre (the mean of the touching
  tips, wrist frame), ramped in around the contact, so the smaller hand's tips close where the human's did;
- squeeze: touching tips are aimed `squeeze_depth` past the surface, toward each other (a position servo
  aimed at the surface exerts no grip);
- targets below `min_tip_height` above the table are raised to it (a measured tip under the table is noise).
Arm: the palm (`right_palm_link`) must sit at the (shifted) wrist pose; `retarget_arm_batch` tracks several
IK branches from frame 0 through time (all demos of a batch at once) and keeps the best; frames whose palm
error exceeds the tolerances are reported unreachable. Base placement and the flange->palm adapter come from
`assets.scene.SceneConfig` / `assets.xarm7.adapter_transform`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import torch

from dextag.assets.objects import get_object
from dextag.assets.scene import SceneConfig
from dextag.assets.wuji_hand import build_hand
from dextag.assets.xarm7 import adapter_transform
from dextag.constants import GEOM_GATE_DISTANCE
from dextag.data.store import open_dataset, write_dataset
from dextag.errors import DextagError
from dextag.geometry import inverse_transform_points, quat_apply, quat_conj, quat_to_mat, transform_points
from dextag.kinematics.chain import XARM_HOME, ArmChain, HandChain
from dextag.kinematics.ik import ArmIKConfig, HandIKConfig, clearance_residual, rot_error, solve_arm, solve_hand
from dextag.retarget.table_check import ARM_TABLE_KEY, arm_table_contact
from dextag.tactile.maps import fingertip_gates
from dextag.tactile.sdf import object_sdf

Tensor = torch.Tensor
F64 = torch.float64
OPEN_HAND = (0.3, 0.0, 0.0, 0.0) + (0.05, 0.0, 0.05, 0.05) * 4  # robot "extended hand" posture for the size ratio
GATE_SOURCES = ("glove", "geometry")


@dataclass
class RetargetConfig:
    hand_ik: HandIKConfig = field(default_factory=HandIKConfig)
    hand_smooth_reg: float = 2e-5  # pass-2 pull toward the moving average, m^2/rad^2
    arm_ik: ArmIKConfig = field(default_factory=ArmIKConfig)
    smooth_window: int = 5  # frames of the moving average
    arm_seeds: int = 16  # IK branches tried from frame 0 (home + random postures); the best one is kept
    # branches within this share of the least joint travel count as equally good; of them the one whose frame-0
    # posture is nearest home wins. Least travel alone flipped the arm between two branches whose travel differs
    # by 0.5 % among variants of one demo (the same first frames), and a teacher scored 68 % on one, 23 % on the other
    arm_travel_tolerance: float = 0.5
    arm_track_iters: int = 4  # solver iterations per frame while tracking, warm-started from the last frame
    arm_track_reg: float = 1e-3  # pull toward the previous frame's joints while tracking (continuity)
    arm_posture_pull: float = 0.02  # per frame, fraction of the way back to the start posture (null space)
    arm_smooth_max: float = 0.05  # rad: the smoothing pass may move a joint this far
    arm_batch: int = 16  # demos whose arms are solved together
    max_joint_jump: float = 0.3  # rad per frame: tracking steps are clamped to it, smoothing may not exceed it
    scale_fingertips: bool = True  # map the human hand size onto the robot's
    grasp_centred: bool = True  # scale about the demo's grasp centre, not the wrist: the robot palm moves toward
    # the object by (1 - scale) x the centre's wrist-frame offset, so the smaller hand closes where the human's did
    grasp_shift_window: int = 25  # frames (0.5 s at 50 fps): the palm shift ramps in around the first contact
    scale_range: tuple[float, float] = (0.7, 1.1)
    squeeze_depth: float = 0.01  # m: fingertips the glove says touch are aimed this far past the surface, toward
    # the other touching tips (a position servo aimed at the surface holds nothing: the grip force needs an error)
    min_tip_height: float | None = 0.003  # m above the table top for fingertip targets (the tip point is on the
    # finger surface: a sim tip touching the pen reads ~0 mm); None: off
    start_squeeze_depth: float = 0.0  # m: the same for the posture a simulation starting at a frame is placed in
    squeeze_window: int = 9  # frames: the gates are averaged over this window, so the squeeze ramps in and out
    dtype: str = "float32"  # hand IK precision (float32: ~2x faster, residuals unchanged at 0.01 mm)
    gate_source: str = "glove"  # glove | geometry: what says a fingertip touches (grasp pivot, squeeze)
    geometry_gate_distance: float = GEOM_GATE_DISTANCE  # m: `geometry` gate, demo fingertip to object surface


@dataclass
class Retargeted:
    hand_qpos: np.ndarray  # (T,20)
    arm_qpos: np.ndarray  # (T,7)
    tip_residual: np.ndarray  # (T,5) m, robot fingertip vs (scaled) target
    tip_target: np.ndarray  # (T,5,3) m, wrist frame, the scaled targets
    scale: float
    palm_pos_error: np.ndarray  # (T,) m
    palm_rot_error: np.ndarray  # (T,) rad
    unreachable: np.ndarray  # (T,) bool
    wrist_pos: np.ndarray  # (T,3) world, the robot palm position (the demo's wrist moved by grasp-centred scaling)
    start_hand_qpos: np.ndarray | None = None  # (T,20) the hand solved without the squeeze (where a start is placed)

    def extras(self) -> dict[str, np.ndarray]:
        start = {} if self.start_hand_qpos is None else {"retarget_start_hand_qpos": self.start_hand_qpos}
        return start | {"retarget_wrist_pos": self.wrist_pos, "retarget_tip_residual": self.tip_residual, "retarget_tip_target": self.tip_target,
                "retarget_scale": np.full(len(self.tip_residual), self.scale),
                "arm_palm_pos_error": self.palm_pos_error, "arm_palm_rot_error": self.palm_rot_error,
                "arm_unreachable": self.unreachable.astype(np.int8)}


def default_chains() -> tuple[HandChain, ArmChain]:
    """The robot hand from B's MJCF builder, the arm placed as in B's default scene."""
    scene = SceneConfig()
    hand = HandChain.from_mjmodel(build_hand().compile())
    mount_pos, mount_quat = adapter_transform(scene.arm)
    yaw = scene.arm_base_yaw
    arm = ArmChain.xarm7(base_pos=scene.arm_base_pos, base_quat=(np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)),
                         mount_pos=mount_pos, mount_quat=mount_quat)
    return hand, arm


def moving_average(x: Tensor, window: int) -> Tensor:
    """Centred moving average along dim 0 (edges: shrinking window)."""
    if window <= 1 or len(x) < 3:
        return x
    k = window // 2
    pad = torch.cat([x[:1].expand(k, *x.shape[1:]), x, x[-1:].expand(k, *x.shape[1:])])
    c = torch.cumsum(torch.cat([torch.zeros_like(pad[:1]), pad]), 0)
    return (c[window:] - c[:-window]) / window


def hand_scale(fingertip_pos: np.ndarray, chain: HandChain, rng: tuple[float, float]) -> float:
    """Robot/human size ratio from the middle fingertip distance to the wrist (extended hand)."""
    human = float(np.percentile(np.linalg.norm(fingertip_pos[:, 2], axis=-1), 95))
    robot = float(chain.fk(torch.tensor([OPEN_HAND], dtype=chain.lower.dtype)).tip_pos[0, 2].norm())
    return float(np.clip(robot / max(human, 1e-6), *rng))


def grasp_pivot(fingertip_pos: np.ndarray, gates: np.ndarray | None) -> np.ndarray:
    """(3,) wrist frame: the demo's grasp centre, the mean of the fingertips over the frames and fingers whose
    tactile gate is on (the glove says they touch); without any contact, the mean of all fingertips."""
    tips = np.asarray(fingertip_pos, dtype=np.float64)
    w = np.zeros(tips.shape[:2]) if gates is None else np.asarray(gates, dtype=np.float64)
    ok = np.isfinite(tips).all(-1)
    w = w * ok
    if w.sum() == 0:
        w = ok.astype(np.float64)
    return (np.nan_to_num(tips) * w[..., None]).sum((0, 1)) / max(w.sum(), 1.0)


def robot_wrist(wrist_pos: np.ndarray, wrist_quat: np.ndarray, pivot: np.ndarray, scale: float,
                weight: np.ndarray | None = None) -> np.ndarray:
    """(T,3) world: the robot palm position that puts the scaled hand's grasp centre on the human's.

    Human tip p (wrist frame) -> robot target scale p about the robot palm w'; with w' = w + R (1 - scale) pivot
    the pivot maps onto itself in the world: w' + R scale pivot = w + R pivot. `weight` (T,) in [0, 1] blends
    the shift in (1 while grasping, 0 on the approach: an unshifted hand keeps clear of the object)."""
    w = np.ones(len(wrist_pos)) if weight is None else np.asarray(weight, dtype=np.float64)
    shift = torch.as_tensor((1.0 - scale) * w[:, None] * np.asarray(pivot)[None], dtype=F64)
    return np.asarray(wrist_pos) + quat_apply(torch.as_tensor(np.asarray(wrist_quat), dtype=F64), shift).numpy()


def grasp_weight(gates: np.ndarray | None, n: int, window: int) -> np.ndarray:
    """(T,) in [0, 1]: 1 from `window // 2` frames before a fingertip gate is on to as long after it goes off,
    ramping over the `window` frames before (the shift is in place when the fingers arrive)."""
    if gates is None:
        return np.ones(n)
    on = torch.as_tensor(np.asarray(gates).any(1), dtype=F64)
    k = window // 2
    padded = torch.nn.functional.pad(on[None, None], (k, k))
    dilated = torch.nn.functional.max_pool1d(padded, 2 * k + 1, stride=1)[0, 0]  # on, widened by k each side
    return moving_average(dilated[:, None], window)[:, 0].numpy()


def demo_gates(demo) -> np.ndarray | None:
    """(T,5) bool tactile fingertip gates of a demo's background-corrected map, None without tactile."""
    if demo.tactile is None:
        return None
    return fingertip_gates(torch.as_tensor(np.nan_to_num(np.asarray(demo.tactile, dtype=np.float32)))).numpy()


def geometric_contact_gates(fingertip_pos: np.ndarray, wrist_pos: np.ndarray, wrist_quat: np.ndarray,
                            object_pos: np.ndarray, object_quat: np.ndarray, parts, distance: float) -> np.ndarray:
    """(T,5) bool: the demo's fingertip (wrist frame) within `distance` of the object's surface (or inside it),
    with the object at its estimated pose. Non-finite frames read False."""
    f64 = lambda a: torch.as_tensor(np.asarray(a), dtype=F64)
    world = transform_points(f64(wrist_pos), f64(wrist_quat), f64(fingertip_pos))
    local = inverse_transform_points(f64(object_pos), f64(object_quat), world)
    ok = torch.isfinite(local).all(-1)
    d = object_sdf(parts, torch.nan_to_num(local).reshape(-1, 3).float()).reshape(ok.shape)
    return ((d < distance) & ok).numpy()


def contact_gates(demo, cfg: RetargetConfig) -> np.ndarray | None:
    """(T,5) bool gates of `cfg.gate_source` for one demo; None: a glove demo without tactile."""
    if cfg.gate_source == "glove":
        return demo_gates(demo)
    if cfg.gate_source == "geometry":
        return geometric_contact_gates(demo.fingertip_pos, demo.wrist_pos, demo.wrist_quat, demo.object_pos,
                                       demo.object_quat, get_object(demo.object).parts, cfg.geometry_gate_distance)
    raise DextagError(f"--gate-source: expected one of {', '.join(GATE_SOURCES)}, found {cfg.gate_source!r}")


def squeeze_targets(tips: Tensor, gates: Tensor, depth: float, window: int) -> Tensor:
    """(T,5,3) fingertip targets with the touching ones moved `depth` toward the centre of the touching tips.

    gates (T,5) bool; a frame squeezes only where >= 2 fingertips touch (one finger alone has nothing to press
    against); the per-finger weight is the gate averaged over `window` frames (a ramp, not a jump)."""
    g = gates.to(tips.dtype) * (gates.sum(1, keepdim=True) >= 2)
    w = moving_average(g, window)  # (T,5)
    centre = (tips * g[..., None]).sum(1, keepdim=True) / g.sum(1, keepdim=True).clamp_min(1.0)[..., None]
    inward = centre - tips
    inward = inward / inward.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    return tips + depth * w[..., None] * inward * (g.sum(1) >= 2)[:, None, None]


def hand_targets(fingertip_pos: np.ndarray, chain: HandChain, cfg: RetargetConfig,
                 gates: np.ndarray | None = None) -> tuple[Tensor, float]:
    """(T,5,3) wrist-frame human fingertips -> robot fingertip targets (T,5,3) (scaled, squeezed) and the scale."""
    ch = chain.to(getattr(torch, cfg.dtype))
    scale = hand_scale(fingertip_pos, ch, cfg.scale_range) if cfg.scale_fingertips else 1.0
    targets = torch.as_tensor(fingertip_pos, dtype=ch.lower.dtype) * scale
    if cfg.squeeze_depth != 0 and gates is not None:  # < 0: backed off the surface
        targets = squeeze_targets(targets, torch.as_tensor(np.asarray(gates, bool)), cfg.squeeze_depth,
                                  cfg.squeeze_window)
    return targets, scale


def above_table(targets: Tensor, wrist_pos: np.ndarray, wrist_quat: np.ndarray, min_height: float) -> Tensor:
    """Wrist-frame fingertip targets (T,5,3) raised (world z) to at least `min_height` above the table top
    (z = 0): a measured fingertip below the table is noise, and a servo aimed into the table presses on it."""
    q = torch.as_tensor(np.asarray(wrist_quat), dtype=F64)[:, None].expand(-1, 5, 4)
    world = torch.as_tensor(np.asarray(wrist_pos), dtype=F64)[:, None] + quat_apply(q, targets.to(F64))
    world[..., 2] = world[..., 2].clamp_min(min_height)
    return quat_apply(quat_conj(q), world - torch.as_tensor(np.asarray(wrist_pos), dtype=F64)[:, None]).to(targets.dtype)


def solve_hand_targets(targets: Tensor, chain: HandChain, cfg: RetargetConfig) -> tuple[Tensor, Tensor]:
    """Fingertip targets (T,5,3) -> q (T,20), residual (T,5): pass 1 from the mid posture, pass 2 warm-started
    and pulled toward pass 1's moving average (temporal smoothness)."""
    ch = chain.to(targets.dtype)
    q0 = ch.mid().expand(len(targets), 20).clone()
    q1, _ = solve_hand(ch, targets, q0, cfg=cfg.hand_ik)
    smooth_cfg = replace(cfg.hand_ik, reg=cfg.hand_smooth_reg, iters=max(cfg.hand_ik.iters // 2, 4))
    return solve_hand(ch, targets, q1, q_ref=moving_average(q1, cfg.smooth_window), cfg=smooth_cfg)


def retarget_hand(fingertip_pos: np.ndarray, chain: HandChain, cfg: RetargetConfig, gates: np.ndarray | None = None):
    """(T,5,3) wrist-frame fingertips (+ (T,5) contact gates) -> q (T,20), residual (T,5), targets (T,5,3), scale."""
    targets, scale = hand_targets(fingertip_pos, chain, cfg, gates)
    q, res = solve_hand_targets(targets, chain, cfg)
    return q, res, targets, scale


def _arm_seeds(arm: ArmChain, n: int, seed: int = 0) -> Tensor:
    """(n,7) IK start postures: home first, then random draws inside the middle of the joint ranges
    (the +-2 pi wrist/forearm rolls limited to +-pi: the other turns are the same postures)."""
    g = torch.Generator().manual_seed(seed)
    lo, hi = arm.lower.clamp(min=-np.pi), arm.upper.clamp(max=np.pi)
    rand = lo + (hi - lo) * (0.15 + 0.7 * torch.rand(n - 1, 7, generator=g, dtype=F64))
    return torch.cat([torch.tensor(XARM_HOME, dtype=F64)[None], rand])


def _choose_branch(n_bad: Tensor, travel: Tensor, home_distance: Tensor, tolerance: float) -> Tensor:
    """(B,) index of the branch per demo from (B,S) unreachable-frame counts, joint travel and frame-0 distance
    from home: the fewest bad frames, then travel within (1 + tolerance) x the least, then nearest home."""
    inf = torch.tensor(float("inf"), dtype=travel.dtype)
    fewest = n_bad == n_bad.min(1, keepdim=True).values
    least = torch.where(fewest, travel, inf).min(1, keepdim=True).values
    near = fewest & (travel <= least * (1.0 + tolerance))
    return torch.where(near, home_distance, inf).argmin(1)


def _pad_time(x: list[Tensor]) -> Tensor:
    """Sequences (T_i,…) -> (B,T_max,…), each padded by repeating its last frame."""
    t_max = max(len(v) for v in x)
    return torch.stack([torch.cat([v, v[-1:].expand(t_max - len(v), *v.shape[1:])]) for v in x])


def _unreachable(pe: Tensor, re: Tensor, cfg: ArmIKConfig) -> Tensor:
    return (pe > cfg.reach_pos_tol) | (re > cfg.reach_rot_tol)


def _under_clearance(origins: Tensor, axes: Tensor, cfg: ArmIKConfig, tol: float = 0.01) -> Tensor:
    """(N,) bool from FK joint origins/axes (N,7,3): an arm clearance point more than `tol` below
    `cfg.table_clearance` (a branch that dips there counts those frames as bad when branches are compared)."""
    if cfg.table_clearance <= 0:
        return torch.zeros(origins.shape[0], dtype=torch.bool)
    res, _ = clearance_residual(origins, axes, cfg.clearance_points, cfg.table_clearance, 1.0)
    return res.amax(-1) > tol


def retarget_arm_batch(wrist_pos: list[np.ndarray], wrist_quat: list[np.ndarray], arm: ArmChain,
                       cfg: RetargetConfig) -> list[tuple[Tensor, Tensor, Tensor, Tensor]]:
    """Palm at the wrist pose for several demos at once: per demo q (T,7), pos err (T,), rot err (T,),
    unreachable (T,) bool.

    1. frame 0 is solved from `arm_seeds` start postures (the redundant 7-DoF arm has many IK branches);
    2. every branch is tracked through time, frame t warm-started from and pulled toward frame t-1 (one
       branch, continuous), all demos x branches in one batch, so the sequential loop costs T small solves;
    3. per demo the branches with the fewest unreachable frames are kept, then those within
       `arm_travel_tolerance` of the least joint travel; of them the one nearest home at frame 0 wins (the same
       first frames give the same branch);
    4. a smoothing pass toward the moving average, kept on frames it moves by <= `arm_smooth_max`;
    Frames left unreachable are reported, not patched from another branch (that would be a jump).
    """
    lengths = [len(p) for p in wrist_pos]
    pos = _pad_time([torch.as_tensor(p, dtype=F64) for p in wrist_pos])  # (B,T,3)
    rot = quat_to_mat(_pad_time([torch.as_tensor(q, dtype=F64) for q in wrist_quat]))  # (B,T,3,3)
    n_demo, t_max = pos.shape[:2]
    seeds = _arm_seeds(arm, cfg.arm_seeds)
    n_seed = len(seeds)
    # 1. start postures: (B*S) solves of frame 0, converged
    p0 = pos[:, 0].repeat_interleave(n_seed, 0)
    r0 = rot[:, 0].repeat_interleave(n_seed, 0)
    start = replace(cfg.arm_ik, iters=2 * cfg.arm_ik.iters)
    q, _, _ = solve_arm(arm, p0, r0, seeds.repeat(n_demo, 1), cfg=start)
    # 2. track every branch through time
    track = replace(cfg.arm_ik, iters=cfg.arm_track_iters, reg=cfg.arm_track_reg)
    qs = torch.empty(n_demo * n_seed, t_max, 7, dtype=F64)
    q_start = q.clone()
    for t in range(t_max):
        # null-space pull back toward the branch's start posture keeps the arm away from the limits it drifts into
        q_ref = q + cfg.arm_posture_pull * (q_start - q)
        q_new, _, _ = solve_arm(arm, pos[:, t].repeat_interleave(n_seed, 0), rot[:, t].repeat_interleave(n_seed, 0),
                                q, q_ref=q_ref, cfg=track)
        q = q + (q_new - q).clamp(-cfg.max_joint_jump, cfg.max_joint_jump)  # continuous even where unreachable
        qs[:, t] = q
    qs = qs.reshape(n_demo, n_seed, t_max, 7)
    pp, rr, origins, axes = arm.fk(qs.reshape(-1, 7))
    pe = (pp.reshape(n_demo, n_seed, t_max, 3) - pos[:, None]).norm(dim=-1)
    re = rot_error(rot[:, None].expand(-1, n_seed, -1, -1, -1).reshape(-1, 3, 3), rr).norm(dim=-1)
    re = re.reshape(n_demo, n_seed, t_max)
    valid = torch.arange(t_max)[None, :] < torch.tensor(lengths)[:, None]  # (B,T)
    dips = _under_clearance(origins, axes, cfg.arm_ik).reshape(pe.shape)
    n_bad = ((_unreachable(pe, re, cfg.arm_ik) | dips) & valid[:, None]).sum(-1).double()
    travel = ((qs[:, :, 1:] - qs[:, :, :-1]).abs().sum(-1) * valid[:, None, 1:]).sum(-1)
    best = _choose_branch(n_bad, travel, (qs[:, :, 0] - torch.tensor(XARM_HOME, dtype=F64)).abs().sum(-1),
                          cfg.arm_travel_tolerance)
    out = []
    smooth = replace(cfg.arm_ik, iters=max(cfg.arm_ik.iters // 3, 5))
    for i, n in enumerate(lengths):
        q1 = qs[i, best[i], :n]
        q2, pe2, re2 = solve_arm(arm, pos[i, :n], rot[i, :n], q1, q_ref=moving_average(q1, cfg.smooth_window),
                                 cfg=smooth)
        moved = (q2 - q1).abs().amax(1) > cfg.arm_smooth_max  # smoothing only nudges: never a new branch or jump
        q2[moved] = q1[moved]
        pe2[moved], re2[moved] = pe[i, best[i], :n][moved], re[i, best[i], :n][moved]
        bad = _unreachable(pe2, re2, cfg.arm_ik)
        out.append((q2, pe2, re2, bad))
    return out


def retarget_arm(wrist_pos: np.ndarray, wrist_quat: np.ndarray, arm: ArmChain, cfg: RetargetConfig):
    """Palm at the wrist pose of one demo: q (T,7), pos err (T,), rot err (T,), unreachable (T,) bool."""
    return retarget_arm_batch([wrist_pos], [wrist_quat], arm, cfg)[0]


def retarget_demos(demos, hand: HandChain, arm: ArmChain, cfg: RetargetConfig = RetargetConfig()) -> list[Retargeted]:
    """Several demos: hands one by one, arms in one batch (see `retarget_arm_batch`)."""
    gates = [contact_gates(d, cfg) for d in demos]
    targets = [hand_targets(d.fingertip_pos, hand, cfg, g) for d, g in zip(demos, gates)]
    wrists = []
    for d, g, (_, scale) in zip(demos, gates, targets):
        pivot = grasp_pivot(d.fingertip_pos, g) if cfg.grasp_centred else np.zeros(3)
        weight = grasp_weight(g, len(d.wrist_pos), cfg.grasp_shift_window)
        wrists.append(robot_wrist(d.wrist_pos, d.wrist_quat, pivot, scale, weight))
    arms = retarget_arm_batch(wrists, [d.wrist_quat for d in demos], arm, cfg)
    out = []
    for d, g, (tips, scale), wrist, (qa, pe, re, bad) in zip(demos, gates, targets, wrists, arms):
        if cfg.min_tip_height is not None:
            tips = above_table(tips, wrist, d.wrist_quat, cfg.min_tip_height)
        q, res = solve_hand_targets(tips, hand, cfg)
        start = None
        if cfg.squeeze_depth > 0 and g is not None:
            # the squeezed hand is a servo target 10 mm inside the object: a simulation started there (a training
            # start in mid-grasp) ejects the object at the first step. Starts take the unsqueezed contact posture.
            contact, _ = hand_targets(d.fingertip_pos, hand, replace(cfg, squeeze_depth=cfg.start_squeeze_depth), g)
            if cfg.min_tip_height is not None:
                contact = above_table(contact, wrist, d.wrist_quat, cfg.min_tip_height)
            start = solve_hand_targets(contact, hand, cfg)[0].double().numpy()
        out.append(Retargeted(q.double().numpy(), qa.numpy(), res.double().numpy(), tips.double().numpy(), scale,
                              pe.numpy(), re.numpy(), bad.numpy(), wrist, start))
    return out


def retarget_demo(demo, hand: HandChain, arm: ArmChain, cfg: RetargetConfig = RetargetConfig()) -> Retargeted:
    return retarget_demos([demo], hand, arm, cfg)[0]


def retarget_dataset(path_in, path_out, cfg: RetargetConfig = RetargetConfig(), progress: bool = True) -> dict:
    """Fill hand_qpos/arm_qpos (+ residual extras) of every demo of `path_in`, write `path_out`."""
    torch.set_num_threads(1)
    ds = open_dataset(path_in)
    hand, arm = default_chains()
    demos, summary = [], {"demos": {}}
    ids = ds.demo_ids
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(ids), desc="retarget", unit="demo")
    for a in range(0, len(ids), cfg.arm_batch):
        group = [ds.load(i) for i in ids[a:a + cfg.arm_batch]]
        for demo, r in zip(group, retarget_demos(group, hand, arm, cfg)):
            demo.hand_qpos, demo.arm_qpos = r.hand_qpos, r.arm_qpos
            demo.extras.update(r.extras())
            on_table = arm_table_contact(r.arm_qpos, r.hand_qpos)
            demo.extras[ARM_TABLE_KEY] = on_table.astype(np.int8)
            demos.append(demo)
            summary["demos"][demo.demo_id] = {
                "frames": int(len(r.arm_qpos)), "scale": round(r.scale, 4),
                "tip_residual_mean_mm": round(float(r.tip_residual.mean() * 1000), 2),
                "unreachable_frames": int(r.unreachable.sum()),
                "arm_table_frames": int(on_table.sum()),
                "palm_pos_error_max_mm": round(float(r.palm_pos_error.max() * 1000), 2)}
        if bar is not None:
            bar.update(len(group))
    if bar is not None:
        bar.close()
    write_dataset(path_out, demos, background=ds.background, catalogue=ds.catalogue,
                  calibration={k: v for k, v in ds.calibration.items()}, source=path_in)
    for key in ("unreachable_frames", "arm_table_frames"):
        summary[key] = int(sum(d[key] for d in summary["demos"].values()))
    summary["tip_residual_mean_mm"] = round(float(np.mean([d["tip_residual_mean_mm"] for d in summary["demos"].values()])), 2)
    return summary

"""Kinematic retargeting of a demo to the robot: fingertips -> 20 WUJI joints, wrist pose -> 7 xArm7 joints.

Hand: the demo's fingertip positions (wrist frame) are scaled by the robot/human hand-size ratio (estimated
per demo from the extended hand: the 95th percentile of the middle fingertip's distance from the wrist),
then solved by batched damped least squares (`retarget.ik.solve_hand`, pinch-preserving thumb-finger
terms) in two passes: pass 1 from the mid posture, pass 2 warm-started from pass 1 and pulled toward its
moving average (temporal smoothness). Arm: the palm (`right_palm_link`) must sit at the wrist pose;
`solve_arm` from the home posture, then a smoothing pass; frames whose palm error exceeds the tolerances
are reported unreachable. Base placement and the flange->palm adapter come from engineer B's
`assets.scene.SceneConfig` / `assets.xarm7.adapter_transform`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from dextag.geometry import quat_to_mat
from dextag.retarget.ik import ArmIKConfig, HandIKConfig, solve_arm, solve_hand
from dextag.retarget.kinematics import XARM_HOME, ArmChain, HandChain

Tensor = torch.Tensor
F64 = torch.float64
OPEN_HAND = (0.3, 0.0, 0.0, 0.0) + (0.05, 0.0, 0.05, 0.05) * 4  # robot "extended hand" posture for the size ratio


@dataclass
class RetargetConfig:
    hand_ik: HandIKConfig = field(default_factory=HandIKConfig)
    hand_smooth_reg: float = 2e-5  # pass-2 pull toward the moving average, m^2/rad^2
    arm_ik: ArmIKConfig = field(default_factory=ArmIKConfig)
    smooth_window: int = 5  # frames of the moving average
    arm_chunk: int = 32  # frames solved together, warm-started from the previous chunk
    max_joint_jump: float = 0.3  # rad per frame: larger steps are re-solved from the previous frame
    scale_fingertips: bool = True  # map the human hand size onto the robot's
    scale_range: tuple[float, float] = (0.7, 1.1)
    dtype: str = "float32"  # hand IK precision (float32: ~2x faster, residuals unchanged at 0.01 mm)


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

    def extras(self) -> dict[str, np.ndarray]:
        return {"retarget_tip_residual": self.tip_residual, "retarget_tip_target": self.tip_target,
                "retarget_scale": np.full(len(self.tip_residual), self.scale),
                "arm_palm_pos_error": self.palm_pos_error, "arm_palm_rot_error": self.palm_rot_error,
                "arm_unreachable": self.unreachable.astype(np.int8)}


def default_chains() -> tuple[HandChain, ArmChain]:
    """The robot hand from B's MJCF builder, the arm placed as in B's default scene."""
    from dextag.assets.scene import SceneConfig
    from dextag.assets.wuji_hand import build_hand
    from dextag.assets.xarm7 import adapter_transform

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


def retarget_hand(fingertip_pos: np.ndarray, chain: HandChain, cfg: RetargetConfig):
    """(T,5,3) wrist-frame fingertips -> q (T,20), residual (T,5), targets (T,5,3), scale."""
    dt = getattr(torch, cfg.dtype)
    ch = chain.to(dt)
    scale = hand_scale(fingertip_pos, ch, cfg.scale_range) if cfg.scale_fingertips else 1.0
    targets = torch.as_tensor(fingertip_pos, dtype=dt) * scale
    q0 = ch.mid().expand(len(targets), 20).clone()
    q1, _ = solve_hand(ch, targets, q0, cfg=cfg.hand_ik)
    smooth_cfg = HandIKConfig(**{**cfg.hand_ik.__dict__, "reg": cfg.hand_smooth_reg, "iters": max(cfg.hand_ik.iters // 2, 4)})
    q2, res = solve_hand(ch, targets, q1, q_ref=moving_average(q1, cfg.smooth_window), cfg=smooth_cfg)
    return q2, res, targets, scale


def retarget_arm(wrist_pos: np.ndarray, wrist_quat: np.ndarray, arm: ArmChain, cfg: RetargetConfig):
    """Palm at the wrist pose: q (T,7), pos err (T,), rot err (T,), unreachable (T,) bool."""
    pos = torch.as_tensor(wrist_pos, dtype=F64)
    rot = quat_to_mat(torch.as_tensor(wrist_quat, dtype=F64))
    # warm start along time: chunk k starts from the last solution of chunk k-1 (one IK branch, continuous)
    q1 = torch.zeros(len(pos), 7, dtype=F64)
    seed = torch.tensor(XARM_HOME, dtype=F64)[None]
    step = ArmIKConfig(**{**cfg.arm_ik.__dict__, "iters": max(cfg.arm_ik.iters // 3, 6)})
    for k, a in enumerate(range(0, len(pos), cfg.arm_chunk)):
        b = min(a + cfg.arm_chunk, len(pos))
        init = seed.expand(b - a, 7).clone()
        q1[a:b], _, _ = solve_arm(arm, pos[a:b], rot[a:b], init, q_ref=init, cfg=cfg.arm_ik if k == 0 else step)
        seed = q1[b - 1:b]
    smooth = ArmIKConfig(**{**cfg.arm_ik.__dict__, "iters": max(cfg.arm_ik.iters // 2, 5)})
    q2, pe, re = solve_arm(arm, pos, rot, q1, q_ref=moving_average(q1, cfg.smooth_window), cfg=smooth)
    bad = (pe > cfg.arm_ik.reach_pos_tol) | (re > cfg.arm_ik.reach_rot_tol)
    more = ArmIKConfig(**{**cfg.arm_ik.__dict__, "iters": 2 * cfg.arm_ik.iters})
    for _ in range(3):  # continuation: a failed frame restarts from its nearest solved neighbour
        if not bad.any() or bad.all():
            break
        good = (~bad).nonzero().squeeze(1)
        idx = bad.nonzero().squeeze(1)
        near = good[(good[None, :] - idx[:, None]).abs().argmin(1)]
        qn, pn, rn = solve_arm(arm, pos[idx], rot[idx], q2[near], q_ref=q2[near], cfg=more)
        fixed = (pn <= cfg.arm_ik.reach_pos_tol) & (rn <= cfg.arm_ik.reach_rot_tol)
        q2[idx[fixed]], pe[idx[fixed]], re[idx[fixed]] = qn[fixed], pn[fixed], rn[fixed]
        bad = (pe > cfg.arm_ik.reach_pos_tol) | (re > cfg.arm_ik.reach_rot_tol)
    # continuity repair: a frame that jumps from its predecessor is re-solved from it (sequentially)
    one = ArmIKConfig(**{**cfg.arm_ik.__dict__, "iters": 20})
    for k in range(1, len(q2)):
        if float((q2[k] - q2[k - 1]).abs().max()) <= cfg.max_joint_jump:
            continue
        qk, pk, rk = solve_arm(arm, pos[k:k + 1], rot[k:k + 1], q2[k - 1:k].clone(), q_ref=q2[k - 1:k], cfg=one)
        ok_before = bool(pe[k] <= cfg.arm_ik.reach_pos_tol and re[k] <= cfg.arm_ik.reach_rot_tol)
        ok_after = bool(pk[0] <= cfg.arm_ik.reach_pos_tol and rk[0] <= cfg.arm_ik.reach_rot_tol)
        if ok_after or not ok_before:
            q2[k], pe[k], re[k] = qk[0], pk[0], rk[0]
    bad = (pe > cfg.arm_ik.reach_pos_tol) | (re > cfg.arm_ik.reach_rot_tol)
    return q2, pe, re, bad


def retarget_demo(demo, hand: HandChain, arm: ArmChain, cfg: RetargetConfig = RetargetConfig()) -> Retargeted:
    q, res, targets, scale = retarget_hand(demo.fingertip_pos, hand, cfg)
    qa, pe, re, bad = retarget_arm(demo.wrist_pos, demo.wrist_quat, arm, cfg)
    return Retargeted(q.double().numpy(), qa.numpy(), res.double().numpy(), targets.double().numpy(), scale,
                      pe.numpy(), re.numpy(), bad.numpy())


def retarget_dataset(path_in, path_out, cfg: RetargetConfig = RetargetConfig(), progress: bool = True) -> dict:
    """Fill hand_qpos/arm_qpos (+ residual extras) of every demo of `path_in`, write `path_out`."""
    from dextag.data.store import open_dataset, write_dataset

    torch.set_num_threads(1)
    ds = open_dataset(path_in)
    hand, arm = default_chains()
    demos, summary = [], {"demos": {}}
    ids = ds.demo_ids
    if progress:
        from tqdm import tqdm

        ids = tqdm(ids, desc="retarget", unit="demo")
    for demo_id in ids:
        demo = ds.load(demo_id)
        r = retarget_demo(demo, hand, arm, cfg)
        demo.hand_qpos, demo.arm_qpos = r.hand_qpos, r.arm_qpos
        demo.extras.update(r.extras())
        demos.append(demo)
        summary["demos"][demo_id] = {
            "frames": int(len(r.arm_qpos)), "scale": round(r.scale, 4),
            "tip_residual_mean_mm": round(float(r.tip_residual.mean() * 1000), 2),
            "unreachable_frames": int(r.unreachable.sum()),
            "palm_pos_error_max_mm": round(float(r.palm_pos_error.max() * 1000), 2)}
    write_dataset(path_out, demos, background=ds.background, catalogue=ds.catalogue,
                  calibration={k: v for k, v in ds.calibration.items()})
    summary["unreachable_frames"] = int(sum(d["unreachable_frames"] for d in summary["demos"].values()))
    summary["tip_residual_mean_mm"] = round(float(np.mean([d["tip_residual_mean_mm"] for d in summary["demos"].values()])), 2)
    return summary

"""The observation groups of the tracking env, named and shaped in one place.

`obs_spec(variant)` returns the ordered `{group: [(term, shape)]}` that `TrackingEnv` builds; the env
asserts every group against it on its first observation and prints the table once. rsl_rl's
`obs_groups`, the models of `dextag.rl` and the deploy manifest read the same spec.

Groups (N = num_envs, F = FUTURE_FRAMES = 16, D = REF_FRAME_DIM = 56):
- `policy`  (N, 951) flat: current reference frame xi_t (D), robot-object state p_t (127), t_sim (768).
- `future`  (N, F, D): reference frames t+2, t+4, ..., t+32 (K = 32, stride 2), same encoding as xi_t.
- `critic`  (N, 3263) flat: policy + future flattened + t_ref (768) + 8-step proprioception-action
  history (648). t_ref is omitted (N, 2495) for the variants `geom_gated` and `no_tactile`.
- `student` (N, 736) flat, deployable without tactile or object state: joints, joint velocities,
  wrist pose (forward kinematics), last action, 8-step history.
- `student_future` (N, F, 7): future target object poses only (position relative to the current
  wrist, world frame; world quaternion wxyz).
The point cloud of the distilled student is added by `dextag.sensors` (issue 8), not here.

Frames: every position is world-frame (z-up, table at z = 0); "rel" terms subtract the current
wrist (or object) position so that the policy is translation invariant; quaternions are wxyz.
"""

from __future__ import annotations

import torch

from dextag.constants import CRITIC_HISTORY, FUTURE_FRAMES, N_ACTIONS, N_FINGERS, TACTILE_PIXELS
from dextag.errors import DextagError
from dextag.geometry import quat_conj, quat_mul

Spec = dict[str, list[tuple[str, tuple[int, ...]]]]

# One reference frame, as the policy sees it (xi_t and each future frame).
REF_FRAME_TERMS: list[tuple[str, int]] = [
    ("ref_joint_pos", N_ACTIONS),  # rad, 27 target joints: arm 7 then hand 20
    ("ref_wrist_pos_rel", 3),  # m, ref wrist - current wrist, world frame
    ("ref_wrist_quat_rel", 4),  # wxyz, ref wrist * conj(current wrist)
    ("ref_fingertip_pos_rel", 3 * N_FINGERS),  # m, ref fingertips (world) - current wrist, thumb->little
    ("ref_object_pos_rel", 3),  # m, ref object - current object, world frame
    ("ref_object_quat_rel", 4),  # wxyz, ref object * conj(current object)
]
REF_FRAME_DIM = sum(d for _, d in REF_FRAME_TERMS)  # 56

# The robot-object state p_t.
STATE_TERMS: list[tuple[str, int]] = [
    ("joint_pos", N_ACTIONS),  # rad
    ("joint_vel", N_ACTIONS),  # rad/s
    ("wrist_pos", 3),  # m, world (height above the table matters)
    ("wrist_quat", 4),  # wxyz, world
    ("wrist_linvel", 3),  # m/s, world
    ("wrist_angvel", 3),  # rad/s, world
    ("fingertip_pos_rel", 3 * N_FINGERS),  # m, fingertips - wrist, world frame
    ("object_pos_rel", 3),  # m, object - wrist, world frame
    ("object_quat", 4),  # wxyz, world
    ("object_linvel", 3),  # m/s
    ("object_angvel", 3),  # rad/s
    ("fingertip_dist", N_FINGERS),  # m, signed fingertip-object distance
    ("last_action", N_ACTIONS),  # normalised [-1, 1]
]
STATE_DIM = sum(d for _, d in STATE_TERMS)  # 127

# One history step (critic and student): proprioception + action.
HISTORY_STEP_TERMS: list[tuple[str, int]] = [("joint_pos", N_ACTIONS), ("joint_vel", N_ACTIONS), ("action", N_ACTIONS)]
HISTORY_STEP_DIM = sum(d for _, d in HISTORY_STEP_TERMS)  # 81

STUDENT_FUTURE_DIM = 7  # object target: pos rel wrist (3) + quat (4)

VARIANTS = ("full", "prox_only", "sim_only", "geom_gated", "no_tactile")
VARIANTS_WITHOUT_T_REF = ("geom_gated", "no_tactile")


def critic_has_t_ref(variant: str) -> bool:
    """The critic sees the reference tactile map except for the geometry-gated and tactile-free variants."""
    check_variant(variant)
    return variant not in VARIANTS_WITHOUT_T_REF


def check_variant(variant: str) -> None:
    if variant not in VARIANTS:
        raise DextagError(f"env config:variant: expected one of {', '.join(VARIANTS)}, found {variant!r}")


def obs_spec(variant: str = "full") -> Spec:
    """The ordered obs groups and their terms with per-env shapes (no leading N)."""
    policy = [("ref_now", (REF_FRAME_DIM,))] + [(n, (d,)) for n, d in STATE_TERMS] + [("t_sim", (TACTILE_PIXELS,))]
    critic = list(policy) + [("future", (FUTURE_FRAMES * REF_FRAME_DIM,))]
    if critic_has_t_ref(variant):
        critic.append(("t_ref", (TACTILE_PIXELS,)))
    critic.append(("history", (CRITIC_HISTORY * HISTORY_STEP_DIM,)))
    student = [
        ("joint_pos", (N_ACTIONS,)),
        ("joint_vel", (N_ACTIONS,)),
        ("wrist_pos", (3,)),
        ("wrist_quat", (4,)),
        ("last_action", (N_ACTIONS,)),
        ("history", (CRITIC_HISTORY * HISTORY_STEP_DIM,)),
    ]
    return {
        "policy": policy,
        "future": [("future", (FUTURE_FRAMES, REF_FRAME_DIM))],
        "critic": critic,
        "student": student,
        "student_future": [("student_future", (FUTURE_FRAMES, STUDENT_FUTURE_DIM))],
    }


def group_shape(spec: Spec, group: str) -> tuple[int, ...]:
    """Per-env shape of a group: flat groups concatenate 1-D terms; a single 2-D term keeps its shape."""
    terms = spec[group]
    if len(terms) == 1 and len(terms[0][1]) > 1:
        return terms[0][1]
    return (sum(s[0] for _, s in terms),)


def format_spec(spec: Spec) -> str:
    """A printable table: one line per group with its shape, then its terms."""
    lines = []
    for group, terms in spec.items():
        lines.append(f"{group:<15} {group_shape(spec, group)}")
        lines += [f"    {name:<24} {shape}" for name, shape in terms]
    return "\n".join(lines)


def encode_frames(tg: dict, s) -> torch.Tensor:
    """Augmented reference frames `tg` {field: (N,K,...)} relative to the sim state `s` -> (N,K,56) (REF_FRAME_DIM)."""
    wp, wq = s.wrist_pos[:, None], s.wrist_quat[:, None]
    op, oq = s.object_pos[:, None], s.object_quat[:, None]
    k = tg["joint_pos"].shape[1]
    return torch.cat([
        tg["joint_pos"],
        tg["wrist_pos"] - wp,
        canonical(quat_mul(tg["wrist_quat"], quat_conj(wq).expand(-1, k, -1))),
        (tg["fingertip_world"] - wp[:, :, None]).flatten(-2),
        tg["object_pos"] - op,
        canonical(quat_mul(tg["object_quat"], quat_conj(oq).expand(-1, k, -1))),
    ], dim=-1)


def canonical(q: torch.Tensor) -> torch.Tensor:
    """Quaternions with w >= 0 (q and -q are the same rotation; the network sees one of them)."""
    return torch.where(q[..., :1] < 0, -q, q)

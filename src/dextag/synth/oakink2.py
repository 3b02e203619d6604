"""SYNTHETIC OakInk2-format trees from the synthetic demonstration generator (physics in the loop).

`dextag data oakink2-fixtures OUT --cup 12 --spoon 12 --stick 12` (the default source `synth`): for each category,
demonstrations are planned by `synth.script.DemoScripter` on that object's shape (the builtin cup / spoon / stick,
whose meshes the tree carries), cut to the right-hand primitive `phases` (`CATEGORY_PHASES`: approach + pickup +
reorient, i.e. grasp, lift and turn, 4-6 s), driven in MuJoCo with the human
hand (`synth.truth.simulate_plan`, the object free),
and judged by the rules the pen and hammer demos pass (`synth.truth.rejection`: on plan, lifted, no penetration,
supported, fingers in order; and the consistency replay). A plan that fails is redrawn (`SynthConfig.max_attempts`);
a demo index none of whose plans holds is dropped and listed, and the generator draws further indices until
`count` primitives per category hold (at most `max_draws`). The simulated truth is written as an OakInk2 sequence
(`data.oakink2_fixtures.write_sequence`, 120 Hz, y-up) and is then read by the real importer.

Keypoints (no MANO model exists here): the human hand's own kinematics in MANO joint order (wrist = the palm frame's
origin; MCP / PIP / DIP = the hand's flexion joints 2-4 of each finger; tips = the EMF fingertip points), carried in
the fixture side field `dextag_synthetic_keypoints`. The importer rebuilds the palm frame from these joints
(`data.importers.mano.palm_frame`), so its wrist frame differs from the generator's by a constant ~8° per hand,
as a real MANO import's would; tip positions are the same points in the world.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Annotated, Literal

import numpy as np
import torch
import tyro

from dextag.data.demo import PHASES
from dextag.data.importers.oakink2 import OAKINK2_FPS
from dextag.data.oakink2_fixtures import (FIXTURE_OBJECTS, PrimitiveMotion, write_fixture, write_sequence,
                                          write_tree_files)
from dextag.errors import DextagError
from dextag.geometry import mat_to_quat, quat_apply
from dextag.synth.config import SynthConfig
from dextag.synth.generate import _Context, _interp, _interp_quat, plan_rng
from dextag.synth.motion import TrueMotion
from dextag.synth.script import DemoScripter
from dextag.synth.truth import (CONTACT_GAP, Truth, object_clearance, part_gaps, rejection, replays_consistently,
                                 simulate_plan)
from dextag.utils.atomic import write_text_atomic

PRIMITIVE_PHASES = ("approach", "pickup", "reorient")
# per category (the same for all three since the spoon's scooping start keeps its bowl above the table:
# `ObjectPlan.functional_clearance`; before, its plans pushed it ~1 cm into the table from the reorientation on)
CATEGORY_PHASES = {"cup": PRIMITIVE_PHASES, "spoon": PRIMITIVE_PHASES, "stick": PRIMITIVE_PHASES}
# dextag finger f (thumb, index, middle, ring, little) -> its MANO joint slots (MCP, PIP, DIP)
MANO_SLOTS = {0: (13, 14, 15), 1: (1, 2, 3), 2: (4, 5, 6), 3: (10, 11, 12), 4: (7, 8, 9)}


@dataclass
class PrimitiveDraw:
    """One physics-checked primitive (None: no plan of this index held) and how it was found."""

    category: str
    index: int
    truth: object | None  # synth.truth.Truth of the kept plan
    who: int
    attempts: int
    rejections: list[str] = field(default_factory=list)
    physics: bool = True  # False: no plan held in physics and the kinematic plan (attempt 0) is kept


def cut(m: TrueMotion, phases: tuple[str, ...]) -> TrueMotion:
    """The leading frames of `m` whose phase is in `phases` (the primitive)."""
    keep = np.isin(m.phase, [PHASES.index(p) for p in phases])
    n = int(np.argmin(keep)) if not keep.all() else len(keep)
    if n < 2:
        raise DextagError(f"phases: expected a plan that starts with one of {', '.join(phases)}, found "
                          f"{PHASES[int(m.phase[0])]!r}")
    return dataclasses.replace(m, t=m.t[:n], wrist_pos=m.wrist_pos[:n], wrist_rot=m.wrist_rot[:n], q=m.q[:n],
                               object_pos=m.object_pos[:n], object_rot=m.object_rot[:n], phase=m.phase[:n],
                               held=m.held[:n], attached=m.attached[:n])


def _plan(ctx: _Context, k: int, attempt: int, phases: tuple[str, ...]) -> tuple[int, TrueMotion]:
    rng = plan_rng(ctx.seed, k, attempt)
    who = int(rng.integers(ctx.cfg.demonstrators))
    return who, cut(DemoScripter(ctx.hands[who], ctx.obj, ctx.cfg.fps, rng).build(), phases)


def hand_object_truth(ctx: _Context, who: int, m: TrueMotion) -> Truth:
    """`synth.truth.derive_truth` without the glove's forces (OakInk2 has no tactile signal; the forces are most of
    its cost): contacts, gaps, penetration, clearance, fingertip poses."""
    hand = ctx.hands[who]
    fk = hand.chain.fk(torch.as_tensor(m.q))
    per, tip, palm, pen = part_gaps(hand, ctx.geoms[who], ctx.obj, m)
    return Truth(m, fk.tip_pos.numpy(), fk.tip_quat.numpy(), mat_to_quat(torch.as_tensor(m.wrist_rot)).numpy(),
                 mat_to_quat(torch.as_tensor(m.object_rot)).numpy(), (tip < CONTACT_GAP).numpy(),
                 (per < CONTACT_GAP).numpy(), (palm < CONTACT_GAP).numpy(), tip.numpy(), pen.numpy(),
                 object_clearance(ctx.obj, m), np.zeros((len(m.t), 0, 0)))


def primitive_rejection(on_plan, truth: Truth, cfg: SynthConfig) -> str | None:
    """The pen / hammer demos' rules (`synth.truth.rejection`) plus one a kinematic plan can break and physics cannot:
    the object sinks into the table by more than `max_penetration`."""
    why = rejection(on_plan, truth, cfg)
    if why is None and truth.object_clearance.min() < -cfg.max_penetration:
        return "object_in_table"
    return why


def draw_primitive(ctx: _Context, k: int, phases: tuple[str, ...], fallback: str = "none") -> PrimitiveDraw:
    """Plan demo index k (attempt a: `plan_rng(seed, k, a)`), cut it to `phases`, simulate it and keep the first
    attempt that passes every rule of the pen / hammer demos. If none does and `fallback` is "kinematic", the
    kinematic plan of attempt 0 is kept when it passes the rules that need no physics (lifted, no penetration,
    supported, fingers in order)."""
    cfg = ctx.cfg
    rejections: list[str] = []
    for attempt in range(cfg.max_attempts):
        who, plan = _plan(ctx, k, attempt, phases)
        motion, on_plan = simulate_plan(plan, ctx.hands[who], ctx.geoms[who], ctx.obj, cfg, stop_early=True)
        if not on_plan.passed:
            rejections.append("off_plan")
            continue
        truth = hand_object_truth(ctx, who, motion)
        why = primitive_rejection(on_plan, truth, cfg)
        if why is None and cfg.require_replay and not replays_consistently(truth, ctx.hands[who], ctx.obj, cfg):
            why = "not_replayable"
        if why is None:
            return PrimitiveDraw(ctx.object_name, k, truth, who, attempt + 1, rejections)
        rejections.append(why)
    if fallback == "kinematic":
        who, plan = _plan(ctx, k, 0, phases)
        truth = hand_object_truth(ctx, who, plan)
        why = primitive_rejection(SimpleNamespace(passed=True), truth, cfg)
        if why is None:
            return PrimitiveDraw(ctx.object_name, k, truth, who, cfg.max_attempts, rejections, physics=False)
        rejections.append(f"kinematic_{why}")
    return PrimitiveDraw(ctx.object_name, k, None, -1, cfg.max_attempts, rejections)


def primitive_motion(truth, hand) -> PrimitiveMotion:
    """The simulated truth (at the generator's rate) as MANO-ordered keypoints at `OAKINK2_FPS`, z-up world."""
    m = truth.motion
    t120 = np.arange(0.0, m.t[-1] + 1e-9, 1.0 / OAKINK2_FPS)
    q = torch.as_tensor(_interp(m.t, m.q, t120))
    wrist_pos = _interp(m.t, m.wrist_pos, t120)
    wrist_quat = _interp_quat(m.t, truth.wrist_quat, t120)
    R = torch.as_tensor(wrist_quat)
    fk = hand.chain.fk(q)
    joints = np.zeros((len(t120), 16, 3))
    joints[:, 0] = wrist_pos
    pose = np.zeros((len(t120), 16, 4))
    pose[..., 0] = 1.0
    pose[:, 0] = wrist_quat
    tip_quat = _interp_quat(m.t, truth.tip_quat, t120)  # (F,5,4) distal link in the palm frame
    for f, slots in MANO_SLOTS.items():
        for j, slot in enumerate(slots):
            joints[:, slot] = wrist_pos + quat_apply(R, fk.link_pos[:, f, j + 1]).numpy()
        pose[:, slots[0]] = tip_quat[:, f]  # MCP carries the finger's whole rotation, PIP / DIP identity
    tips = wrist_pos[:, None] + quat_apply(R[:, None].expand(-1, 5, 4), torch.as_tensor(
        _interp(m.t, truth.tip_pos, t120))).numpy()
    return PrimitiveMotion(object_pos=_interp(m.t, m.object_pos, t120),
                           object_quat=_interp_quat(m.t, truth.object_quat, t120), joints=joints, tips=tips, pose=pose)


def generate_tree(root: str | Path, per_category: dict[str, int], seed: int = 0,
                  phases: tuple[str, ...] | None = None, cfg: SynthConfig = SynthConfig(),
                  max_draws: int | None = None, fallback: str = "none", progress: bool = True) -> dict:
    """Write the tree; returns its summary (also written as `<root>/fixture_summary.json`)."""
    root = Path(root)
    bad = [c for c in per_category if c not in FIXTURE_OBJECTS]
    if bad:
        raise DextagError(f"--categories: expected some of {', '.join(FIXTURE_OBJECTS)}, found {bad[0]!r}")
    write_tree_files(root, per_category)
    rng = np.random.default_rng([seed, 1 << 23])  # sequence names and world offsets
    t0 = time.perf_counter()
    summary = {"source": "synth", "seed": seed, "max_attempts": cfg.max_attempts, "fallback": fallback,
               "phases": {c: list(phases or CATEGORY_PHASES[c]) for c in per_category},
               "categories": {}, "sequences": []}
    k_seq = 0
    for category, count in per_category.items():
        ctx = _Context.build(category, "clean", seed, root, cfg)
        kept, dropped, attempts, rejections, seconds, kinematic = 0, [], [], [], [], 0
        t_cat = time.perf_counter()
        limit = max_draws if max_draws is not None else 3 * count
        k = 0
        while kept < count and k < limit:
            t_draw = time.perf_counter()
            d = draw_primitive(ctx, k, phases or CATEGORY_PHASES[category], fallback)
            attempts.append(d.attempts)
            rejections += d.rejections
            if d.truth is None:
                dropped.append(k)
            else:
                seq = write_sequence(root, category, k_seq, rng, primitive_motion(d.truth, ctx.hands[d.who]),
                                     gap=k_seq == 0)
                summary["sequences"].append({"name": seq.name, "category": category, "demo_index": k,
                                             "physics_checked": d.physics,
                                             "seconds": round(float(d.truth.motion.t[-1]), 2)})
                seconds.append(float(d.truth.motion.t[-1]))
                kinematic += not d.physics
                kept += 1
                k_seq += 1
            if progress:
                state = "dropped" if d.truth is None else ("kept" if d.physics else "kept (kinematic plan)")
                print(f"{category} demo {k}: {state} after {d.attempts} plan(s) in physics, "
                      f"{time.perf_counter() - t_draw:.1f} s ({kept}/{count})", file=sys.stderr, flush=True)
            k += 1
        summary["categories"][category] = {
            "kept": kept, "kept_physics_checked": kept - kinematic, "kept_kinematic": kinematic, "requested": count,
            "demo_indices_drawn": k, "dropped_indices": dropped,
            "plans_simulated": int(sum(attempts)),
            "physics_acceptance_rate": round((kept - kinematic) / max(sum(attempts), 1), 3),
            "rejections": {r: rejections.count(r) for r in sorted(set(rejections))},
            "primitive_seconds": {"min": round(min(seconds), 2), "max": round(max(seconds), 2),
                                  "mean": round(float(np.mean(seconds)), 2)} if seconds else None,
            "wall_s": round(time.perf_counter() - t_cat, 1)}
        if kept < count:
            raise DextagError(f"{category}: expected {count} primitives that hold in physics, found {kept} after "
                              f"{k} demo indices ({sum(attempts)} plans); raise --max-draws")
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    write_text_atomic(root / "fixture_summary.json", json.dumps(summary, indent=1))
    return summary


def main(argv: list[str]) -> int:
    """`dextag data oakink2-fixtures OUT [--source synth|scripted] [--cup N --spoon N --stick N] [--seed K]`."""
    @dataclass
    class Args:  # noqa: D106
        """Write a SYNTHETIC OakInk2-format tree under OUT (never real OakInk2 data)."""

        out: Annotated[Path, tyro.conf.Positional]
        source: Literal["synth", "scripted"] = "synth"
        """synth: physics-checked primitives of the synthetic demonstration generator (cut to --phases);
        scripted: the small kinematic script of `data.oakink2_fixtures` (tests; --seconds long)"""
        cup: int = 12
        """sequences of cup"""
        spoon: int = 12
        """sequences of spoon"""
        stick: int = 12
        """sequences of stick"""
        seed: int = 0
        phases: tuple[str, ...] | None = None
        """synth: the leading phases of each demonstration kept as the right-hand primitive (default per category:
        approach pickup reorient)"""
        max_draws: int | None = None
        """synth: demo indices tried per category before giving up (default 3 x the count)"""
        max_attempts: int = SynthConfig().max_attempts
        """synth: plans simulated per demo index until one holds in physics (0: none, the kinematic plans only; see
        README for the measured rates per category)"""
        fallback: Literal["none", "kinematic"] = "kinematic"
        """synth: when no plan of an index holds in physics, keep its kinematic plan (listed in fixture_summary.json)"""
        seconds: float = 2.5
        """scripted: length of each right-hand primitive, s"""

    args = tyro.cli(Args, args=argv, prog="dextag data oakink2-fixtures")
    counts = {c: n for c, n in (("cup", args.cup), ("spoon", args.spoon), ("stick", args.stick)) if n > 0}
    if not counts:
        raise DextagError("--cup/--spoon/--stick: expected at least one positive count, found none")
    if args.source == "scripted":
        truth = write_fixture(args.out, per_category=counts, seconds=args.seconds, seed=args.seed)
        print(f"{args.out}: {len(truth)} scripted synthetic OakInk2-format sequences {counts}")
        return 0
    cfg = dataclasses.replace(SynthConfig(), max_attempts=args.max_attempts)
    summary = generate_tree(args.out, counts, args.seed, tuple(args.phases) if args.phases else None, cfg,
                            max_draws=args.max_draws,
                            fallback=args.fallback)
    print(json.dumps(summary))
    return 0

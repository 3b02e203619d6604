"""Phase scripting of one demonstration: approach -> pickup -> in-hand reorientation -> functional -> place.

Produces the *true* motion at `fps`: wrist pose (world), the 20 human joint angles, the object pose (world),
the phase label and which fingers are meant to hold the object. Rules:
- the object rests on the table (its rest pose, SE(2) sampled) until the hand has closed on it, and again
  after it is put down; in between it moves rigidly with the palm (object-in-palm pose interpolated
  between the pickup and the functional grasp during reorientation);
- held fingers follow contact targets fixed in the object frame (interpolated between the two grasps),
  every other part of the hand is pushed out of the object by `grasp.contact_ik` (penetration <= squeeze).
World frame: z up, table top z = 0; the demonstrator stands at -x (where the robot base is) and reaches +x.
"""

from __future__ import annotations

import numpy as np
import torch

from dextag.geometry import mat_to_quat, quat_to_mat
from dextag.paths.segments import sample_segments
from dextag.paths.writing import PenWritingConfig, text_tip_path, writing_segments
from dextag.synth.grasp import (Grasp, GraspTemplate, HandGeometry, _project_to_offset, _rot_between, _sdf_and_normal,
                                contact_ik, finger_contact_gap, finger_of_body, hand_object_gaps, release_penetrating,
                                posture, synthesize_grasp)
from dextag.synth.human_hand import HumanHand, body_frames
from dextag.synth.motion import (PHASE_ID, PLANS, TrueMotion, _interp_on_handle, _palm_down_rot, _rot, _slerp_rot,
                                 min_jerk)
from dextag.synth.object_geom import ObjectGeom

Tensor = torch.Tensor
F64 = torch.float64
APPROACH_BACKOFF = 0.06  # m: the approach ends with the hand moving this far in along its palm normal
APPROACH_GAP = 0.002  # m: what a table-aware preshape (`_preshape(table=...)`) keeps from the object on the way in
PRESHAPE_ALPHAS = torch.linspace(0.1, 1.0, 10, dtype=F64)  # opening steps tried along a joint-space line
PRESHAPE_PATH = torch.linspace(0.25, 1.0, 4, dtype=F64)  # points on the closing line, as fractions of a step


class DemoScripter:
    """Builds a `TrueMotion` for one demo of `obj` with `hand`; all randomness from `rng`."""

    def __init__(self, hand: HumanHand, obj: ObjectGeom, fps: float, rng: np.random.Generator, write_letters: int = 0,
                 word_rng: np.random.Generator | None = None):
        self.hand, self.obj, self.fps, self.rng = hand, obj, fps, rng
        self.write_letters = write_letters  # > 0: a writing demo writes a word of this many random letters
        self.word_rng = word_rng  # draws the word and its placement (default: rng); its own stream keeps the plan
        self.geom = HandGeometry.of(hand)
        self.plan = PLANS[obj.name]
        self.samples = obj.cached_samples()

    # --- helpers ---------------------------------------------------------------------------------
    def _frames(self, duration: float) -> int:
        return max(int(round(duration * self.fps)), 2)

    def _rest_pose(self, xy: np.ndarray, yaw: float) -> tuple[Tensor, Tensor]:
        quat = self.obj.rest_quat(yaw)
        z = self.obj.rest_height(quat, self.samples) + 0.0005
        return torch.tensor([xy[0], xy[1], z], dtype=F64), quat_to_mat(quat)

    def _grasp(self, template: GraspTemplate, rot_palm: Tensor, table: tuple[Tensor, float] | None = None) -> Grasp:
        return synthesize_grasp(self.hand, self.geom, self.obj, template, rot_palm, self.rng, n_candidates=10,
                                table=table)

    def _grasp_gaps(self, g: Grasp, qs: Tensor) -> Tensor:
        """(M, capsules) hand-object gaps of the hand at joints qs (M,20) with the object at grasp g's pose."""
        m = len(qs)
        cap_gap, _ = hand_object_gaps(self.hand, self.geom, self.obj, qs, torch.zeros(m, 3, dtype=F64),
                                      torch.eye(3, dtype=F64).expand(m, 3, 3), g.obj_pos.expand(m, 3),
                                      g.obj_rot.expand(m, 3, 3))
        return cap_gap

    def _preshape(self, g: Grasp, opening: float = 0.018, table: tuple[Tensor, float] | None = None) -> Tensor:
        """Joints with the held pads backed off `opening` m from their targets (for closing and releasing).

        `table` (world up in the object frame, object-origin height, as `synthesize_grasp`'s): the grasp closes on an
        object resting on the table (a pickup). Each held finger is then opened by its own step
        (`_preshape_per_finger`), or, where that finds none, all of them along the joint-space line toward the `open`
        posture, by the smallest step that clears every held pad by `opening` with no hand part deeper than 2.5 mm in
        the object along the way (else the Cartesian back-off below). Cartesian back-off targets can be out of reach
        there (a thumb under the handle's equator would have to back off into the table): the IK then hooks the
        finger against its joint limits, and closing from there sweeps it through the object. The preshape must also
        let the hand come in along its palm normal (the approach's last `APPROACH_BACKOFF` m) with no part within
        `APPROACH_GAP` of the object, and keep every hand part above the table: a wrap around a cup's body otherwise
        sweeps the thumb through the cup on the way in and knocks it over."""
        held = torch.zeros(1, 5, dtype=torch.bool)
        held[0, list(g.template.contact_fingers)] = True
        q_open = posture("open")
        if table is not None:
            q = self._preshape_per_finger(g, opening, table)  # first: each finger by its own step
            if q is not None:
                return q
            fingers = list(g.template.contact_fingers)
            alphas, path = PRESHAPE_ALPHAS, PRESHAPE_PATH
            frac = (alphas[:, None] * path[None]).reshape(-1)  # (A*4,)
            mask = torch.zeros(20, dtype=F64)
            for f in fingers:
                mask[4 * f:4 * f + 4] = 1.0
            qs = g.q[None] + frac[:, None] * mask * (q_open - g.q)[None]
            cap_gap = self._grasp_gaps(g, qs)
            per, _ = finger_contact_gap(self.geom, cap_gap, torch.ones(len(qs), 1, dtype=F64))
            per = per.reshape(len(alphas), len(path), 5)
            clear = (per[:, -1, fingers] >= opening).all(1)  # the preshape itself clears every held pad
            clean = (cap_gap.amin(1).reshape(len(alphas), len(path)) >= -0.0025).all(1)  # closing sweeps nothing
            clean &= self._approach_clear(qs.reshape(len(alphas), len(path), 20)[:, -1], g, table)
            ok = (clear & clean).nonzero()
            if len(ok):
                return qs.reshape(len(alphas), len(path), 20)[int(ok[0]), -1]
        pad = self.hand.pad_chain.fk(g.q[None]).tip_pos[0]
        center = g.obj_pos + g.obj_rot @ self.obj.handle_center
        away = pad - center
        away = away / away.norm(dim=-1, keepdim=True)
        q0 = 0.5 * (g.q + q_open)
        q, _ = contact_ik(self.hand, self.geom, self.obj, q0[None], g.obj_pos[None], g.obj_rot[None],
                          (pad + opening * away)[None], held, iters=6)
        return q[0]

    def _preshape_per_finger(self, g: Grasp, opening: float, table: tuple[Tensor, float]) -> Tensor | None:
        """Each held finger opened by its own smallest step along one of two joint-space lines: toward the `open`
        posture, or straightening its two distal joints (a wrap's thumb opened toward `open` swings into a cup), so
        its pad clears the object by `opening` and closing sweeps no part deeper than the grasp's own contact
        (+0.5 mm, at least 2.5 mm). One step for all fingers leaves the fast-opening ones 5-6 cm out and the first pad
        in shoves a light object aside. None where a finger has no such step or the hand cannot come in clear
        (`_approach_clear`)."""
        fingers = list(g.template.contact_fingers)
        alphas, path = PRESHAPE_ALPHAS, PRESHAPE_PATH
        frac = (alphas[:, None] * path[None]).reshape(-1)  # (A*P,)
        straight = g.q.clone()
        straight.view(5, 4)[:, 2:] = 0.0
        lines = torch.stack([posture("open") - g.q, straight - g.q])  # (2,20)
        qs = g.q[None, None] + frac[None, :, None] * lines[:, None]  # (2,A*P,20)
        m = qs.shape[0] * qs.shape[1]
        per, _ = finger_contact_gap(self.geom, self._grasp_gaps(g, qs.reshape(m, 20)), torch.ones(m, 1, dtype=F64))
        per = per.reshape(2, len(alphas), len(path), 5)
        cap0 = self._grasp_gaps(g, g.q[None])
        floor = torch.minimum(finger_contact_gap(self.geom, cap0, torch.ones(1, 1, dtype=F64))[0][0] - 0.0005,
                              torch.tensor(-0.0025, dtype=F64))  # (5,)
        ok = (per[:, :, -1] >= opening) & (per >= floor).all(2)  # (2,A,5)
        q = g.q.clone()
        for f in fingers:
            cand = [(float(alphas[a]), line) for line in range(2) for a in range(len(alphas)) if ok[line, a, f]]
            if not cand:
                return None
            a, line = min(cand)
            q[4 * f:4 * f + 4] = g.q[4 * f:4 * f + 4] + a * lines[line, 4 * f:4 * f + 4]
        return q if bool(self._approach_clear(q[None], g, table)[0]) else None

    def _approach_clear(self, q: Tensor, g: Grasp, table: tuple[Tensor, float]) -> Tensor:
        """(A,) bool per candidate preshape q (A,20): the hand at q, backed off 0 < d <= `APPROACH_BACKOFF` along its
        palm normal from grasp g, keeps `APPROACH_GAP` from the object, and every hand part is above the table."""
        a = len(q)
        ds = torch.linspace(0.0, APPROACH_BACKOFF, 7, dtype=F64)[1:]
        qq = q.repeat_interleave(len(ds), 0)
        obj_pos = g.obj_pos[None] + ds.repeat(a)[:, None] * torch.tensor([1.0, 0.0, 0.0], dtype=F64)
        m = len(qq)
        eye = torch.eye(3, dtype=F64).expand(m, 3, 3)
        cap_gap, palm_gap = hand_object_gaps(self.hand, self.geom, self.obj, qq, torch.zeros(m, 3, dtype=F64), eye,
                                             obj_pos, g.obj_rot.expand(m, 3, 3))
        off = (torch.minimum(cap_gap.amin(1), palm_gap.amin(1)) >= APPROACH_GAP).reshape(a, len(ds)).all(1)
        up_o, h0 = table
        pn = g.obj_rot @ up_o.to(F64)  # world up in the palm frame
        fk = self.hand.chain.fk(q)
        bpos, brot = body_frames(fk, torch.zeros(a, 3, dtype=F64), torch.eye(3, dtype=F64).expand(a, 3, 3))
        pts = bpos[:, self.geom.cap_body] + (brot[:, self.geom.cap_body] @ self.geom.cap_pos[None, :, :, None]).squeeze(-1)
        height = pts @ pn + (h0 - float(pn @ g.obj_pos)) - self.geom.cap_r  # above the table, at the grasp
        return off & (height.amin(1) >= 0.0)

    # --- the script ------------------------------------------------------------------------------
    def build(self) -> TrueMotion:
        rng, obj, plan = self.rng, self.obj, self.plan
        reach = torch.tensor([1.0, 0.0, 0.0], dtype=F64)
        xy = np.array([rng.uniform(-0.06, 0.06), rng.uniform(-0.08, 0.08)])
        # long objects lie roughly across the reach direction, the hammer head to the thumb side
        yaw = float(rng.uniform(np.pi / 2 - 0.5, np.pi / 2 + 0.5))
        if obj.upright:
            yaw = float(rng.uniform(*(plan.rest_yaw or (-np.pi, np.pi))))
        o_pos0, o_rot0 = self._rest_pose(xy, yaw)

        # pickup grasp: palm down over the handle (side grasp for an upright cup)
        handle_w = o_rot0 @ obj.handle_axis
        if obj.upright:
            to_obj = torch.tensor([1.0, 0.0, 0.0], dtype=F64)
            w_rot_nom = torch.stack([to_obj, torch.tensor([0.0, 0.0, 1.0], dtype=F64),
                                     torch.linalg.cross(to_obj, torch.tensor([0.0, 0.0, 1.0], dtype=F64))], 1)
        else:
            w_rot_nom = _palm_down_rot(handle_w, reach)
        w_rot_nom = _rot(rng.normal(0, 0.08, 3)) @ w_rot_nom
        table = (o_rot0[2], float(o_pos0[2])) if plan.pickup_on_table else None  # world up, object frame
        g1 = self._grasp(plan.pickup, w_rot_nom.T @ o_rot0, table)
        w_rot_g1 = o_rot0 @ g1.obj_rot.T
        w_pos_g1 = o_pos0 - w_rot_g1 @ g1.obj_pos

        # functional grasp: the handle along the plan's palm direction
        if not plan.regrasp:
            r_f = g1.obj_rot
        elif plan.functional_axis_palm is None:
            r_f = _rot(g1.obj_rot @ obj.handle_axis * (plan.functional_roll + rng.normal(0, 0.1))) @ g1.obj_rot
        else:
            axis_f = torch.tensor(plan.functional_axis_palm, dtype=F64)
            r_f = _rot(axis_f / axis_f.norm() * (plan.functional_roll + rng.normal(0, 0.1))) @ _rot_between(
                obj.handle_axis, axis_f / axis_f.norm())
        g2 = self._grasp(plan.functional, r_f) if plan.regrasp else g1

        T = {k: self._frames(v) for k, v in dict(
            approach=rng.uniform(1.2, 2.0), close=rng.uniform(0.5, 0.8), lift=rng.uniform(0.6, 1.0),
            reorient=rng.uniform(1.5, 2.8), functional=rng.uniform(2.5, 6.0), place=rng.uniform(1.3, 2.2),
            release=rng.uniform(0.4, 0.7), retreat=rng.uniform(0.3, 0.6)).items()}
        seg_wp, seg_wr, seg_q, seg_op, seg_or, seg_ph, seg_att, seg_held = [], [], [], [], [], [], [], []
        none = np.zeros(5, bool)

        def add(wp, wr, q, op, orr, phase, attached, held):
            n = len(wp)
            seg_wp.append(np.asarray(wp))
            seg_wr.append(np.asarray(wr))
            seg_q.append(np.asarray(q))
            seg_op.append(np.asarray(op))
            seg_or.append(np.asarray(orr))
            seg_ph.append(np.full(n, PHASE_ID[phase], np.int8))
            seg_att.append(np.full(n, attached))
            seg_held.append(np.tile(held, (n, 1)))

        held1 = np.isin(np.arange(5), plan.pickup.contact_fingers)
        held2 = np.isin(np.arange(5), plan.functional.contact_fingers)
        q_open = posture("open") + torch.as_tensor(rng.normal(0, 0.04, 20))
        q_pre1 = self._preshape(g1, table=table)

        # 1. approach: from a start pose 25-35 cm back and up, to 6 cm above the grasp, then down
        n = T["approach"]
        u = min_jerk(np.linspace(0, 1, n))
        back = torch.tensor([-rng.uniform(0.04, 0.12), rng.uniform(-0.1, 0.1), rng.uniform(0.12, 0.2)], dtype=F64)
        above = w_pos_g1 - APPROACH_BACKOFF * w_rot_g1[:, 0]  # backed off along the palm normal
        if plan.approach_behind:  # further back along the palm normal than `above`, then sideways and up
            start = above + back[0] * w_rot_g1[:, 0] + back * torch.tensor([0.0, 1.0, 1.0], dtype=F64)
        else:
            start = w_pos_g1 + back
        w_rot_start = _rot(rng.normal(0, 0.25, 3)) @ w_rot_g1
        k = int(0.65 * n)
        path = np.concatenate([
            start.numpy() + min_jerk(np.linspace(0, 1, k))[:, None] * (above - start).numpy(),
            above.numpy() + min_jerk(np.linspace(0, 1, n - k))[:, None] * (w_pos_g1 - above).numpy()])
        wr = _slerp_rot(w_rot_start, w_rot_g1, np.clip(u / 0.7, 0, 1)).numpy()
        qs = q_open.numpy() + u[:, None] * (q_pre1 - q_open).numpy()
        add(path, wr, qs, np.tile(o_pos0, (n, 1)), np.tile(o_rot0, (n, 1, 1)), "approach", False, none)

        # 2. pickup: close the fingers, then lift with the object
        n = T["close"]
        u = min_jerk(np.linspace(0, 1, n))
        add(np.tile(w_pos_g1, (n, 1)), np.tile(w_rot_g1, (n, 1, 1)), q_pre1.numpy() + u[:, None] * (g1.q - q_pre1).numpy(),
            np.tile(o_pos0, (n, 1)), np.tile(o_rot0, (n, 1, 1)), "pickup", False, held1 & (u[-1] > 0))
        n = T["lift"]
        u = min_jerk(np.linspace(0, 1, n))
        lift = rng.uniform(0.10, 0.16)
        w_pos_lift = w_pos_g1 + torch.tensor([0.0, 0.0, lift], dtype=F64)
        wp = w_pos_g1.numpy() + u[:, None] * (w_pos_lift - w_pos_g1).numpy()
        add(wp, np.tile(w_rot_g1, (n, 1, 1)), np.tile(g1.q, (n, 1)), None, None, "pickup", True, held1)

        # 4. functional motion (planned before the reorientation, which has to end where it starts)
        f_wp, f_wr, f_op, f_or = self._functional(g2, T["functional"], w_pos_lift)
        # 3. reorientation: object-in-palm from g1 to g2, the wrist from the lift pose to the functional start
        n = T["reorient"]
        u = min_jerk(np.linspace(0, 1, n))
        wp = w_pos_lift.numpy() + u[:, None] * (f_wp[0] - w_pos_lift.numpy())
        wp[:, 2] += 0.03 * np.sin(np.pi * u)
        wr = _slerp_rot(w_rot_g1, torch.as_tensor(f_wr[0]), u).numpy()
        rel_p = g1.obj_pos.numpy() + u[:, None] * (g2.obj_pos - g1.obj_pos).numpy()
        rel_r = _slerp_rot(g1.obj_rot, g2.obj_rot, u)
        q_lin = g1.q.numpy() + u[:, None] * (g2.q - g1.q).numpy()
        both = held1 & held2
        tgt1 = ((g1.targets - g1.obj_pos) @ g1.obj_rot)  # pad targets in the object frame
        tgt2 = ((g2.targets - g2.obj_pos) @ g2.obj_rot)
        tgt_obj = _interp_on_handle(obj, tgt1, tgt2, u)
        tgt_obj = _project_to_offset(obj, tgt_obj, self.hand.pad_radius - plan.functional.squeeze, iters=6)
        tgt_palm = torch.as_tensor(rel_p)[:, None] + tgt_obj @ rel_r.transpose(1, 2)
        held_t = torch.zeros(n, 5, dtype=torch.bool)
        held_t[:, torch.as_tensor(both)] = True
        q_re, _ = contact_ik(self.hand, self.geom, obj, torch.as_tensor(q_lin), torch.as_tensor(rel_p), rel_r, tgt_palm,
                             held_t, iters=20)
        op = wp + np.einsum("tij,tj->ti", wr, rel_p)
        orr = wr @ rel_r.numpy()
        add(wp, wr, q_re.numpy(), op, orr, "reorient", True, both)
        add(f_wp, f_wr, np.tile(g2.q, (len(f_wp), 1)), f_op, f_or, "functional", True, held2)

        # 5. place: carry the object to a rest pose, put it down, open the hand, retreat
        n = T["place"]
        u = min_jerk(np.linspace(0, 1, n))
        xy_end = xy + rng.normal(0, 0.03, 2)
        place_rot = self._place_rot(g2, yaw + rng.normal(0, 0.3))
        o_pos_end, o_rot_end = self._rest_pose(xy_end, 0.0)
        o_rot_end = place_rot
        o_pos_end = torch.tensor([xy_end[0], xy_end[1], self.obj.rest_height(mat_to_quat(place_rot), self.samples)
                                  + 0.0005], dtype=F64)
        op = f_op[-1] + u[:, None] * (o_pos_end.numpy() - f_op[-1])
        op[:, 2] += 0.05 * np.sin(np.pi * u)
        orr = _slerp_rot(torch.as_tensor(f_or[-1]), o_rot_end, u).numpy()
        wr = orr @ g2.obj_rot.numpy().T
        wp = op - np.einsum("tij,j->ti", wr, g2.obj_pos.numpy())
        add(wp, wr, np.tile(g2.q, (n, 1)), op, orr, "place", True, held2)
        n = T["release"]
        u = min_jerk(np.linspace(0, 1, n))
        q_pre2 = self._preshape(g2)
        add(np.tile(wp[-1], (n, 1)), np.tile(wr[-1], (n, 1, 1)), g2.q.numpy() + u[:, None] * (q_pre2 - g2.q).numpy(),
            np.tile(op[-1], (n, 1)), np.tile(orr[-1], (n, 1, 1)), "place", False, none)
        n = T["retreat"]
        u = min_jerk(np.linspace(0, 1, n))
        back = wp[-1] - 0.06 * wr[-1][:, 0] + np.array([0, 0, 0.04])
        add(wp[-1] + u[:, None] * (back - wp[-1]), np.tile(wr[-1], (n, 1, 1)), np.tile(q_pre2, (n, 1)),
            np.tile(op[-1], (n, 1)), np.tile(orr[-1], (n, 1, 1)), "place", False, none)

        wp, wr, q = np.concatenate(seg_wp), np.concatenate(seg_wr), np.concatenate(seg_q)
        # attached frames that were left None (lift) follow the palm with the pickup grasp
        op_list, or_list = [], []
        for k_seg, (o, r) in enumerate(zip(seg_op, seg_or)):
            if o.ndim == 0 or o.dtype == object:
                w_p, w_r = seg_wp[k_seg], seg_wr[k_seg]
                o = w_p + np.einsum("tij,j->ti", w_r, g1.obj_pos.numpy())
                r = w_r @ g1.obj_rot.numpy()
            op_list.append(o)
            or_list.append(r)
        t = np.arange(len(wp)) / self.fps
        motion = TrueMotion(self.fps, t, wp, wr, q, np.concatenate(op_list), np.concatenate(or_list),
                            np.concatenate(seg_ph), np.concatenate(seg_held), np.concatenate(seg_att), [g1, g2])
        return self._cleanup(motion)

    def _place_rot(self, g: Grasp, yaw: float) -> Tensor:
        """Rest orientation for putting the object down from grasp g: the palm origin highest above the object."""
        best, best_score = None, -np.inf
        for k in range(12):
            cand = quat_to_mat(self.obj.rest_quat(yaw + (k * np.pi / 6 if self.obj.upright else 0.0)))
            if not self.obj.upright and self.obj.symmetric:
                cand = cand @ _rot(self.obj.handle_axis * (k * np.pi / 6))
            elif not self.obj.upright and k >= 4:
                break
            elif not self.obj.upright:  # yaw or yaw + pi, lying on either face (turned pi about the handle)
                cand = quat_to_mat(self.obj.rest_quat(yaw + np.pi * (k % 2))) @ _rot(self.obj.handle_axis * np.pi * (k // 2))
            wr = cand @ g.obj_rot.T
            # the palm origin as high above the object as possible (never under the table), palm rather down
            height = float(-(wr @ g.obj_pos)[2])
            score = height + 0.02 * float(-wr[2, 0])
            if score > best_score:
                best, best_score = cand, score
        return best

    def _stroke_tip_path(self, n: int, w_pos0: Tensor, motion: str) -> np.ndarray:
        """(n,3) tip path of 2-4 random straight-ish strokes near the wrist (z: tip height above the table)."""
        rng = self.rng
        n_strokes = int(rng.integers(2, 5))
        centre = np.array([w_pos0[0] + rng.uniform(0.0, 0.06), w_pos0[1] + rng.uniform(-0.05, 0.05)])
        tip_xy = np.zeros((n, 2))
        tip_z = np.zeros(n)
        bounds = np.linspace(0, n, n_strokes + 1).astype(int)
        cursor = centre.copy()
        for s in range(n_strokes):
            a, b = bounds[s], bounds[s + 1]
            m = b - a
            uu = np.linspace(0, 1, m)
            ang = rng.uniform(-np.pi, np.pi)
            length = rng.uniform(0.02, 0.05)
            curve = rng.uniform(-0.01, 0.01)
            d = np.array([np.cos(ang), np.sin(ang)])
            nrm = np.array([-d[1], d[0]])
            stroke = cursor + np.outer(min_jerk(uu), d * length) + np.outer(np.sin(np.pi * uu), nrm * curve)
            tip_xy[a:b] = stroke
            lift = 0.015 * (np.clip(1 - uu / 0.15, 0, 1) + np.clip((uu - 0.85) / 0.15, 0, 1))
            tip_z[a:b] = lift if motion == "write" else 0.02 + 0.02 * np.sin(np.pi * uu)
            cursor = stroke[-1] + rng.normal(0, 0.01, 2)
        tip_z[:3] = np.maximum(tip_z[:3], 0.015)
        return np.concatenate([tip_xy, tip_z[:, None]], 1)

    def _word_tip_path(self, w_pos0: Tensor, direction: float) -> np.ndarray:
        """(T,3) tip path writing `write_letters` random capitals with `dextag traj`'s stroke font, baseline along
        world yaw `direction` (where the tip points), starting near the wrist; the timing of `dextag traj pen`
        (straight at a constant speed along a stroke, lifted 15 mm between strokes)."""
        rng = self.word_rng or self.rng
        letters = "".join(rng.choice(list("ABCDEFGHIJKLMNOPQRSTUVWXYZ"), self.write_letters))
        origin = (float(w_pos0[0]) + rng.uniform(-0.02, 0.02), float(w_pos0[1]) + rng.uniform(-0.04, 0.02))
        cfg = PenWritingConfig(text=letters, origin=origin, letter_height=rng.uniform(0.03, 0.04), yaw=direction,
                               write_speed=rng.uniform(0.04, 0.06), travel_speed=rng.uniform(0.07, 0.09),
                               fps=self.fps)
        strokes = text_tip_path(cfg)
        start = strokes[0][0] + np.array([0.0, 0.0, cfg.lift_height])
        track = sample_segments(start, np.array([1.0, 0, 0, 0]), writing_segments(strokes, cfg, lambda p: p,
                                                                                    np.array([1.0, 0, 0, 0])),
                                self.fps, "pen_writing")
        return track.object_pos

    def _functional(self, g: Grasp, n: int, w_pos0: Tensor):
        """Wrist and object poses (n frames) of the functional motion with grasp g."""
        rng, obj = self.rng, self.obj
        u = np.linspace(0, 1, n)
        motion = self.plan.motion
        if motion in ("write", "scoop"):
            # pen tip (handle +axis end) on the table, the pen tilted 50-70 deg, strokes in the plane
            el = rng.uniform(np.deg2rad(50), np.deg2rad(70))
            psi = rng.uniform(-0.4, 0.4)
            tip_dir = torch.tensor([np.cos(el) * np.cos(psi), np.cos(el) * np.sin(psi), -np.sin(el)], dtype=F64)
            base = _rot_between(obj.handle_axis, tip_dir)
            best, best_score = None, -np.inf
            for k in range(16):  # roll about the pen axis: palm as level as possible, fingers forward
                r = _rot(tip_dir * (k * np.pi / 8)) @ base
                wr = r @ g.obj_rot.T
                score = float(-wr[2, 0] + 0.5 * wr[0, 2])
                if score > best_score:
                    best, best_score = r, score
            o_rot = best
            tip_local = obj.handle_center + obj.handle_half * obj.handle_axis
            rim = np.array([0.0, 0.0, obj.handle_radius * float(np.cos(el)) + 0.0005])  # lowest rim point, axis end
            if motion == "write" and self.write_letters > 0:
                tip = self._word_tip_path(w_pos0, psi) + rim
                n = len(tip)
            else:
                tip = self._stroke_tip_path(n, w_pos0, motion) + rim
            o_rot_t = np.tile(o_rot.numpy(), (n, 1, 1))
            op = tip - np.einsum("tij,j->ti", o_rot_t, tip_local.numpy())
            if self.plan.functional_clearance is not None:  # the whole object above the table, not only the tip
                low = float((self.samples.numpy() @ o_rot.numpy().T)[:, 2].min()) + op[:, 2]
                op[:, 2] += np.maximum(self.plan.functional_clearance - low, 0.0)
            wr = o_rot_t @ g.obj_rot.numpy().T
            wp = op - np.einsum("tij,j->ti", wr, g.obj_pos.numpy())
            return wp, wr, op, o_rot_t
        # swings (hammer, stick), pouring (cup): rotations about a wrist axis with the palm sideways
        x_p = np.array([0.0, 1.0, 0.0])
        y_p = np.array([0.0, 0.0, 1.0])
        wr0 = torch.as_tensor(np.stack([x_p, y_p, np.cross(x_p, y_p)], 1)) @ _rot(rng.normal(0, 0.1, 3))
        if motion == "pour":
            wr0 = torch.as_tensor(np.stack([np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.array([0, -1.0, 0])], 1))
        n_sw = int(rng.integers(2, 5))
        amp = rng.uniform(np.deg2rad(25), np.deg2rad(45)) if motion != "pour" else rng.uniform(0.8, 1.3)
        phase = (1 - np.cos(2 * np.pi * n_sw * u)) / 2 if motion != "pour" else np.sin(np.pi * u) ** 2
        axis_local = np.array([1.0, 0.0, 0.0]) if motion != "pour" else np.array([0.0, 0.0, 1.0])
        wr = np.stack([(wr0 @ _rot(axis_local * (amp * ph))).numpy() for ph in phase])
        wp = np.tile(w_pos0.numpy() + np.array([0.02, 0.0, 0.08]), (n, 1))
        wp[:, 2] -= 0.04 * phase
        op = wp + np.einsum("tij,j->ti", wr, g.obj_pos.numpy())
        orr = wr @ g.obj_rot.numpy()
        # keep the whole object above the table
        low = np.min((self.samples.numpy() @ orr.transpose(0, 2, 1))[..., 2] + op[:, None, 2], axis=1)
        dz = max(0.0, 0.02 - float(low.min()))
        wp[:, 2] += dz
        op[:, 2] += dz
        return wp, wr, op, orr

    def _cleanup(self, m: TrueMotion) -> TrueMotion:
        """Re-solve every frame: held pads on their grasp targets, the rest of the hand out of the object."""
        wr = torch.as_tensor(m.wrist_rot)
        wp = torch.as_tensor(m.wrist_pos)
        rel_r = wr.transpose(1, 2) @ torch.as_tensor(m.object_rot)
        rel_p = (wr.transpose(1, 2) @ (torch.as_tensor(m.object_pos) - wp)[..., None]).squeeze(-1)
        q = torch.as_tensor(m.q)
        held = torch.as_tensor(m.held)
        cap_gap, _ = hand_object_gaps(self.hand, self.geom, self.obj, q, torch.zeros_like(wp),
                                      torch.eye(3, dtype=F64).expand(len(q), 3, 3), rel_p, rel_r)
        near = (cap_gap.amin(1) < 0.003) | held.any(1)  # only frames where the hand is at the object
        if near.any():
            pad = self.hand.pad_chain.fk(q[near]).tip_pos
            table = (wr[near][:, 2, :], wp[near][:, 2])  # world z in the palm frame
            q_new, _ = contact_ik(self.hand, self.geom, self.obj, q[near], rel_p[near], rel_r[near], pad, held[near],
                                  iters=6, plane=table)
            q = q.clone()
            q[near] = release_penetrating(self.hand, self.geom, self.obj, q_new, rel_p[near], rel_r[near])
        lifted = torch.as_tensor(m.attached) & held.any(1)
        rel_p = self._keep_support(q, rel_p, rel_r, lifted, world=(wp, wr))
        q, rel_p, rel_r = self._hold_unsupported(q, rel_p, rel_r, lifted)
        m.q = q.numpy()
        m.object_rot[m.attached] = (wr @ rel_r)[torch.as_tensor(m.attached)].numpy()
        att = torch.as_tensor(m.attached)
        m.object_pos[m.attached] = (wp + (wr @ rel_p[..., None]).squeeze(-1))[att].numpy()
        return m

    def _support_count(self, q: Tensor, rel_p: Tensor, rel_r: Tensor, touch: float = 0.0005) -> Tensor:
        eye = torch.eye(3, dtype=F64).expand(len(q), 3, 3)
        cap_gap, palm_gap = hand_object_gaps(self.hand, self.geom, self.obj, q, torch.zeros_like(rel_p), eye, rel_p,
                                             rel_r)
        per, palm = finger_contact_gap(self.geom, cap_gap, palm_gap)
        return (per < touch).sum(1) + (palm < touch).long()

    def _hold_unsupported(self, q: Tensor, rel_p: Tensor, rel_r: Tensor, lifted: Tensor):
        """Frames still held by < 2 parts repeat the hand-object configuration of the nearest supported frame."""
        bad = lifted & (self._support_count(q, rel_p, rel_r) < 2)
        good = (lifted & ~bad).nonzero().squeeze(1)
        if not bad.any() or len(good) == 0:
            return q, rel_p, rel_r
        q, rel_p, rel_r = q.clone(), rel_p.clone(), rel_r.clone()
        for i in bad.nonzero().squeeze(1).tolist():
            j = int(good[(good - i).abs().argmin()])
            q[i], rel_p[i], rel_r[i] = q[j], rel_p[j], rel_r[j]
        return q, rel_p, rel_r

    def _keep_support(self, q: Tensor, rel_p: Tensor, rel_r: Tensor, lifted: Tensor, touch: float = 0.0005,
                      world: tuple[Tensor, Tensor] | None = None) -> Tensor:
        """Where a held object touches fewer than 2 hand parts, slide it (palm frame) onto the nearest free finger.

        `world` = (wrist_pos (T,3), wrist_rot (T,3,3)): a slide that would push the object into the table is refused."""
        eye = torch.eye(3, dtype=F64).expand(len(q), 3, 3)
        zero = torch.zeros(len(q), 3, dtype=F64)
        fingers = torch.as_tensor(self.geom.cap_body)
        fing = finger_of_body(fingers)
        rel_p = rel_p.clone()
        for _ in range(3):
            cap_gap, palm_gap = hand_object_gaps(self.hand, self.geom, self.obj, q, zero, eye, rel_p, rel_r)
            per = torch.stack([cap_gap[:, fing == f].amin(1) for f in range(5)], 1)
            n_touch = (per < touch).sum(1) + (palm_gap.amin(1) < touch).long()
            bad = lifted & (n_touch < 2)
            if not bad.any():
                break
            for i in bad.nonzero().squeeze(1).tolist():
                free = torch.where(per[i] < touch, torch.full_like(per[i], np.inf), per[i])
                f = int(free.argmin())
                samples = (fing == f).nonzero().squeeze(1)
                s_i = samples[cap_gap[i, samples].argmin()]
                fk = self.hand.chain.fk(q[i:i + 1])
                b = int(self.geom.cap_body[s_i])
                p = fk.link_pos.reshape(20, 3)[b - 1] + fk.link_rot.reshape(20, 3, 3)[b - 1] @ self.geom.cap_pos[s_i]
                p_obj = (p - rel_p[i]) @ rel_r[i]
                _, nrm = _sdf_and_normal(self.obj, p_obj[None])
                trial = rel_p[i] + rel_r[i] @ nrm[0] * (float(free[f]) + touch)
                cg, pg = hand_object_gaps(self.hand, self.geom, self.obj, q[i:i + 1], zero[:1], eye[:1], trial[None],
                                          rel_r[i:i + 1])
                if world is not None:  # nor for the table (z = 0)
                    w_p, w_r = world
                    low = float((w_p[i, 2] + (w_r[i] @ (trial[:, None] + rel_r[i] @ self.samples.T))[2]).min())
                    if low < -0.0005:
                        continue
                if float(torch.minimum(cg.amin(), pg.amin())) >= -0.0025:  # never trade support for penetration
                    rel_p[i] = trial
        return rel_p

"""eval.rollout and eval.metrics against hand-computed values on a scripted fake env."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from dextag.errors import DextagError
from dextag.eval.metrics import format_pm, mean_std, summarize
from dextag.eval.rollout import rollout


class ScriptedEnv:
    """Env i ends its episode after `ends[i]` steps; per-step terms are fixed numbers per env.

    Reference maps have contact on every frame t >= 2; the simulated map equals the reference for env 0
    (agreement 1) and is empty for env 1 (agreement exp(-4 * mean |N(blur(ref))|)).
    """

    def __init__(self, ends=(3, 5), mode="eval"):
        self.cfg = SimpleNamespace(mode=mode)
        self.ends = torch.tensor(ends)
        self.num_envs = len(ends)
        self.refs = SimpleNamespace(ids=[f"r{i}" for i in range(len(ends))], num_refs=len(ends), frame=self._frame,
                                    leading_phases=self._no_phases)
        self.state = SimpleNamespace(object_pos=torch.zeros(self.num_envs, 3), fingertip_dist=torch.zeros(self.num_envs, 5))
        self.ref_idx = torch.arange(self.num_envs)
        self.t = torch.zeros(self.num_envs, dtype=torch.long)
        self.tactile_map = torch.zeros(self.num_envs, 768)
        self._completion = torch.full((self.num_envs,), float("nan"))

    def _frame(self, ref, t, names=None):
        m = torch.zeros(len(ref), 768)
        m[t >= 2, :10] = 2.0
        return {"tactile": m}

    @staticmethod
    def _no_phases(names):
        raise DextagError("references: expected phase labels, found none")

    def reset(self):
        self.t[:] = 0
        return {}

    def step(self, actions):
        self.t += 1
        done = self.t >= self.ends
        self.tactile_map = self._frame(self.ref_idx, self.t)["tactile"]
        self.tactile_map[1] = 0.0
        one = torch.ones(self.num_envs)
        self.last_reward_terms = {"object_pos": 0.5 * one, "object_rot": 0.25 * one, "wrist_pos": 0.1 * one,
                                  "wrist_rot": 0.2 * one, "hand_joints": torch.tensor([0.3, 0.7])}
        self.last_terminations = {"object_pos": done & (torch.arange(self.num_envs) == 0)}
        self._completion[done] = self.t[done].float() / 10
        self.t[done] = 0  # the env resets and keeps running
        return {}, torch.zeros(self.num_envs), done, {}

    def reference_completion(self):
        return self._completion.clone()


def test_rollout_metrics_by_hand():
    env = ScriptedEnv()
    res = rollout(env, lambda obs: torch.zeros(env.num_envs, 27))
    np.testing.assert_allclose(res.completion, [0.3, 0.5])
    np.testing.assert_allclose(res.obj, [0.75, 0.75])
    np.testing.assert_allclose(res.hand, [0.6, 1.0])
    np.testing.assert_array_equal(res.steps, [3, 5])
    assert res.termination == {"object_pos": 1}
    # env 0: frames 2 (t=2 step, not done) -> identical maps -> r_tac = 1
    assert res.agreement[0] == pytest.approx(1.0)
    # env 1: frames t = 2, 3, 4 in contact, simulated map empty: r_tac = exp(-4 * E) with E > 0
    from dextag.tactile import similarity_reward

    ref = env._frame(torch.tensor([1]), torch.tensor([2]))["tactile"].reshape(1, 24, 32)
    expected = float(similarity_reward(torch.zeros_like(ref), ref)[0])
    assert expected < 1.0
    assert res.agreement[1] == pytest.approx(expected)
    assert [r["ref"] for r in res.rows()] == ["r0", "r1"]


def test_rollout_needs_eval_mode():
    with pytest.raises(DextagError, match="eval mode"):
        rollout(ScriptedEnv(mode="train"), lambda obs: None)


def test_mean_std_and_format():
    assert mean_std([1.0, 3.0]) == (2.0, 1.0)
    assert mean_std([1.0, math.nan, 3.0]) == (2.0, 1.0)
    assert math.isnan(mean_std([])[0])
    assert format_pm([0.875, 0.835, 0.915], scale=100) == "87.5 ± 3.3"
    assert format_pm([math.nan]) == "–"
    s = summarize([{"completion": 0.5, "obj": 1.0, "hand": 2.0, "agreement": math.nan},
                   {"completion": 1.0, "obj": 1.0, "hand": 2.0, "agreement": 0.5}])
    assert s["completion"]["mean"] == 0.75 and s["agreement"]["mean"] == 0.5


def test_pickups_by_hand():
    """Lifted at least 3 cm (or 80 % of the reference's own lift) and tracked to the end of the pickup phase."""
    from dextag.eval.rollout import pickups

    z = torch.zeros(5, 10, 3)
    z[:3, 4, 2] = 0.05  # references 0-2 lift the object 5 cm within their pickup phase (frames 0-4)
    z[3, 6, 2] = 0.02  # reference 3 lifts it only 2 cm, within its 8-frame phase
    z[4, 3, 2] = 0.001  # reference 4 does not lift it
    refs = SimpleNamespace(object_pos=z, leading_phases=lambda names: torch.tensor([5, 5, 5, 8, 5]))
    steps = np.array([4, 4, 9, 9, 9])  # episode steps: reference 0 times out at the phase's last frame (4)
    ended_by = ["end", "object_pos", "end", "object_pos", "end"]
    lift = np.array([0.04, 0.04, 0.02, 0.017, 0.05])
    got = pickups(refs, steps, ended_by, lift)
    # 0: carried and lifted; 1: ended at the segment's last frame; 2: lifted 2 < 3 cm; 3: 17 mm >= 0.8 x 20 mm
    # and tracked past frame 7; 4: the reference lifts nothing
    np.testing.assert_array_equal(got[:4], [1.0, 0.0, 0.0, 1.0])
    assert math.isnan(got[4])
    assert np.isnan(pickups(SimpleNamespace(leading_phases=ScriptedEnv._no_phases), steps, ended_by, lift)).all()


def test_finger_contact_f1_by_hand():
    """F1 of the simulated fingertip gates against the glove's, counted on the frames given only."""
    from dextag.eval.rollout import contact_f1, finger_gate_hits

    sim = torch.tensor([[1, 1, 0, 0, 0], [1, 1, 1, 1, 1], [0, 0, 0, 0, 0]], dtype=torch.bool)
    ref = torch.tensor([[1, 0, 1, 0, 0], [1, 1, 1, 1, 1], [0, 0, 0, 0, 0]], dtype=torch.bool)
    hits = finger_gate_hits(sim, ref, torch.tensor([True, False, True]))
    assert hits["tp"].tolist() == [1, 0, 0] and hits["fp"].tolist() == [1, 0, 0] and hits["fn"].tolist() == [1, 0, 0]
    f1 = contact_f1(hits)
    assert f1[0] == pytest.approx(2 / (2 + 1 + 1))  # thumb both; index only sim; middle only glove
    assert math.isnan(f1[1]) and math.isnan(f1[2])  # frame not counted / no finger touching in either map


class FingerEnv(ScriptedEnv):
    """ScriptedEnv whose contact frames also press pixel 12, inside the middle finger's tip region."""

    def _frame(self, ref, t, names=None):
        m = super()._frame(ref, t, names)["tactile"]
        m[t >= 2, 12] = 2.0
        return {"tactile": m}


def test_rollout_contact_f1_scripted():
    """Env 0's simulated map is the reference: F1 1; env 1's is empty: F1 0 (the glove's finger never matched)."""
    from dextag.tactile import fingertip_gates

    env = FingerEnv()
    gates = fingertip_gates(env._frame(torch.tensor([0]), torch.tensor([2]))["tactile"])
    assert gates.tolist() == [[False, False, True, False, False]]
    res = rollout(env, lambda obs: torch.zeros(env.num_envs, 27))
    assert res.contact_f1.tolist() == [1.0, 0.0]
    assert [r["contact_f1"] for r in res.rows()] == [1.0, 0.0]

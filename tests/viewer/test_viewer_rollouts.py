"""The rollout files `dextag eval` saves for `dextag view RUN`: what the env did, step by step, read back."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dextag.errors import DextagError
from dextag.eval.rollout import rollout
from dextag.eval.rollout_file import RolloutRecorder, read_rollout


def record_run(make_env, hold_refs, run, length=12):
    """Replay 2 hold references in eval mode with the recorder; also keep the env's own per-step values."""
    env = make_env(hold_refs(m=2, length=length), num_envs=2, mode="eval")
    recorder, seen = RolloutRecorder(env, count=2), []

    def hook(env, active):
        recorder(env, active)
        seen.append({"alive": active.clone(), "qpos": env.state.qpos.clone(), "t": env.t.clone(),
                     "map": env.tactile_map.clone(), "terms": {k: v.clone() for k, v in env.last_reward_terms.items()}})

    result = rollout(env, lambda obs: env.reference_action(), on_step=hook)
    paths = recorder.write(run / "eval" / "rollouts" / "train", result.ids, result.ended_by, env.refs.object)
    return env, result, paths, seen


def test_recorder_saves_each_step_the_env_took(make_env, hold_refs, tmp_path):
    env, result, paths, seen = record_run(make_env, hold_refs, tmp_path)
    assert [p.name for p in paths] == ["hold_0.npz", "hold_1.npz"]
    for i, path in enumerate(paths):
        r = read_rollout(path)
        kept = [s for s in seen if bool(s["alive"][i])]
        # every step but the one that ended the episode (after it the env has reset that world)
        assert len(r["frame"]) == len(kept) == result.steps[i] - 1
        np.testing.assert_array_equal(r["frame"], np.arange(1, len(kept) + 1))  # from frame 0, one frame a step
        np.testing.assert_allclose(r["qpos"], torch.stack([s["qpos"][i] for s in kept]).numpy())
        np.testing.assert_allclose(r["sim_map"].reshape(len(kept), -1), torch.stack([s["map"][i] for s in kept]).numpy(),
                                   rtol=1e-3, atol=1e-3)  # float16
        for k in kept[0]["terms"]:
            np.testing.assert_allclose(r[f"term/{k}"], [float(s["terms"][k][i]) for s in kept], rtol=1e-6)
        # a hold reference: every reference frame is the start pose
        np.testing.assert_allclose(r["ref_joint_pos"], env.refs.joint_pos[i, 1:len(kept) + 1].numpy())
        assert r["ref_id"] == f"hold_{i}" and r["object"] == "pen" and r["ended_by"] == result.ended_by[i]
        assert r["dt"] == pytest.approx(0.02)


def test_read_rollout_refuses_other_files_in_one_line(tmp_path):
    text = tmp_path / "a.npz"
    text.write_text("not a zip")
    wrong = tmp_path / "b.npz"
    np.savez(wrong, format=np.asarray("something-else/1"), frame=np.arange(3))
    short = tmp_path / "c.npz"
    np.savez(short, format=np.asarray("dextag-rollout/1"), frame=np.arange(3), qpos=np.zeros((2, 34)))
    for path, words in ((text, "unreadable"), (wrong, "format"), (short, "qpos")):
        with pytest.raises(DextagError) as err:
            read_rollout(path)
        assert "\n" not in str(err.value) and words in str(err.value) and str(path) in str(err.value)

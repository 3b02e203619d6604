"""Replay floor diagnostic for a pickup task: per reference completion, end reason, max object lift,
fingertip-object distances at the reference lift."""
import sys, json, torch, numpy as np
from dextag.rl.config import TrainConfig
from dextag.rl.env_factory import make_env
torch.set_num_threads(1)
refs, task = sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "pen-pickup"
cfg = TrainConfig(refs=refs, task=task)
env = make_env(cfg, "eval", None)
env.reset()
m = env.refs.num_refs
z0 = env.state.object_pos[:m, 2].clone()
from dextag.data.store import open_dataset
from dextag.rl.env_factory import CONTROL_DT
import numpy as np
ds = open_dataset(refs)
lift_step = []
for rid in env.refs.ids:
    d = ds.load(rid); tz = np.asarray(d.extras["true_object_pos"])[:, 2]
    lift_step.append(int(round(d.t[int(np.argmax(tz > tz[0] + 0.01))] / CONTROL_DT)))
print("lift steps", lift_step)
alive = torch.ones(m, dtype=torch.bool)
maxlift = torch.zeros(m); steps = torch.zeros(m, dtype=torch.long)
reason = ["timeout"] * m
dist_at_lift = [None] * m
ncontact = torch.zeros(m)
for k in range(int(env.refs.lengths.max())):
    tg = env._targets(env.refs.frame(env.ref_idx, env.t + 1))
    tgt_z = tg["object_pos"][:m, 2]
    obs, r, done, ex = env.step(env.reference_action())
    s = env.state
    for i in range(m):
        if not alive[i]:
            continue
        if done[i]:
            alive[i] = False
            rs = [k2 for k2, v in env.last_terminations.items() if bool(v[i])]
            reason[i] = ",".join(rs) or "timeout"
            continue
        steps[i] += 1
        maxlift[i] = max(maxlift[i], float(s.object_pos[i, 2] - z0[i]))
        if dist_at_lift[i] is None and k + 1 >= lift_step[i]:
            dist_at_lift[i] = ([round(float(x) * 1000, 1) for x in s.fingertip_dist[i]],
                "wristerr", round(float((s.wrist_pos[i] - tg["wrist_pos"][i]).norm()) * 1000, 1),
                "objerr", round(float((s.object_pos[i] - tg["object_pos"][i]).norm()) * 1000, 1),
                "refdist", [round(float(x) * 1000, 1) for x in tg["fingertip_dist"][i]] if "fingertip_dist" in tg else None,
                "tip-ref", [round(float(x) * 1000, 1) for x in (s.fingertip_pos[i] - tg["fingertip_world"][i]).norm(dim=-1)])
print("mean completion", float(torch.nanmean(env.reference_completion())))
for i in range(m):
    print(env.refs.ids[i], f"comp={float(env.reference_completion()[i]):.3f}", "steps", int(steps[i]), "/", int(env.refs.lengths[i]),
          "end", reason[i], f"maxlift={maxlift[i]*1000:.1f}mm", "tipdist@lift", dist_at_lift[i])

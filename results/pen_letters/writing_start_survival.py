"""Open-loop replay (and with --policy, the run's policy) started at the first writing frame of each training
reference: control steps until the episode ends. python writing_start_survival.py RUN REFS.h5 [OFFSET] [--policy]"""
import sys, numpy as np, torch, dataclasses
from pathlib import Path
from dextag.rl.config import load_config
from dextag.rl.train import resolve_factory, load_policy, split_ids
from dextag.eval.rollout import rollout
from dextag.data.store import open_dataset
torch.set_num_threads(1)
run, refs = Path(sys.argv[1]), sys.argv[2]
offset = int(sys.argv[3]) if len(sys.argv) > 3 else 0
cfg = load_config(run / "config.json")
cfg = dataclasses.replace(cfg, refs=refs)
ids = split_ids(cfg.split, "train")
env = resolve_factory(cfg.env_factory)(cfg, "eval", ids)
ds = open_dataset(refs)
starts = torch.tensor([int(np.flatnonzero(ds.load(r).phase == 4)[0]) + offset for r in env.refs.ids])
m = env.refs.num_refs
env._sample_starts = lambda i: (i % m, starts[i % m].to(i.device))
for name, act in [("replay", lambda obs: env.reference_action())] + ([("policy", load_policy(run, env)[0])] if "--policy" in sys.argv else []):
    res = rollout(env, act)
    print(name, "steps", res.steps.astype(int).tolist(), "ended", res.ended_by)
if "--trace" in sys.argv:
    with torch.inference_mode():
        env.reset()
        p0 = env.state.object_pos[:m].clone()
        for k in range(6):
            env.step(env.reference_action())
            d = (env.state.object_pos[:m] - p0) * 1000
            print(k, [tuple(round(float(x), 1) for x in d[i]) for i in range(4)])  # pen displacement (mm) since the start, first 4 references

"""Probe: in the training distribution (train mode), does a tactile-gated squeeze earn more return than the replay?

Usage: python rsi.py REFS.h5 FRAME0_FRACTION [noaug]   (a third argument switches the SE(2)+scale augmentation off)
"""
import sys, torch
from dextag.rl.config import TrainConfig
from dextag.rl.env_factory import make_env
from dextag import tactile
torch.set_num_threads(1)
cfg = TrainConfig(refs=sys.argv[1], task="pen-pickup", action_mode="residual", budget="cpu", num_envs=128, frame0_fraction=float(sys.argv[2]))
flex = torch.zeros(27)
for f in range(5):
    for k in (0, 2, 3):
        flex[7 + 4 * f + k] = 1.0
for c in (0.0, 0.4):
    env = make_env(cfg, "train", None)
    env.cfg.augment.enabled = len(sys.argv) < 4
    print("augment", env.cfg.augment.enabled)
    obs = env.reset()
    rew_sum, done_n, steps, lens = 0.0, 0, 0, []
    ep_len = torch.zeros(128)
    with torch.inference_mode():
        for t in range(300):
            m = env.refs.frame(env.ref_idx, env.t + 1, names=("tactile",))["tactile"]
            g = tactile.fingertip_gates(m).float()
            gate27 = torch.zeros(128, 27)
            for f in range(5):
                gate27[:, 7 + 4 * f: 11 + 4 * f] = g[:, f:f + 1]
            obs, r, d, info = env.step(c * flex * gate27)
            rew_sum += float(r.sum()); steps += 128; ep_len += 1
            d = d.bool()
            lens += ep_len[d].tolist(); ep_len[d] = 0; done_n += int(d.sum())
    comp = [c_ for _, c_ in env.completion_log]
    print(f"squeeze {c}: reward/step {rew_sum/steps:.3f}  episodes {done_n}  mean len {sum(lens)/max(len(lens),1):.1f}  mean completion {sum(comp)/max(len(comp),1):.3f}", flush=True)

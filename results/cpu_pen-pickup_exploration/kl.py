"""Instrument PPO: KL per minibatch and the learning rate, a few iterations of the real training path."""
import sys, torch
from pathlib import Path
import rsl_rl.algorithms.ppo as ppo_mod
from dextag.rl.config import TrainConfig, PPOConfig
from dextag.rl import train as T
torch.set_num_threads(1)
log = []
orig_update = ppo_mod.PPO.update
def patched(self, *a, **k):
    actor = self.actor
    f = actor.get_kl_divergence
    def kl(old, new):
        out = f(old, new); log.append((float(out.mean()), self.learning_rate, float(new[1].mean()) if len(new) > 1 else 0.0)); return out
    actor.get_kl_divergence = kl
    r = orig_update(self, *a, **k)
    print("it: kl per minibatch", [f"{x[0]:.3g}" for x in log], "lr", f"{log[-1][1]:.2e}", "std", f"{log[-1][2]:.3f}", flush=True)
    log.clear()
    return r
ppo_mod.PPO.update = patched
kw = dict(arg.split("=") for arg in sys.argv[2:])
ppo = PPOConfig(**{k: (float(v) if k in ("desired_kl","learning_rate","entropy_coef") else int(v)) for k, v in kw.items() if k in ("desired_kl","learning_rate","num_learning_epochs","num_mini_batches")})
from dextag.rl.config import model_preset
m = model_preset("small"); m.init_std = float(kw.get("init_std", 0.1))
cfg = TrainConfig(refs=sys.argv[1], task="pen-pickup", action_mode="residual", budget=kw.get("budget", "6144"), num_envs=int(kw.get("envs", 64)), ppo=ppo, model=m)
T.train(cfg, Path(kw.get("out", "/tmp/probe/run_kl")), progress=False)

"""ManipTrans' two policies as rsl_rl actor models (`dextag.envs.maniptrans` has the env side).

- `ImitatorActor`: the hand imitator. dextag's `TactileTCNActor` whose object inputs (`hidden_policy` columns of the
  flat groups, `hidden_future` columns of every future frame; `envs.maniptrans.hand_only_columns`) are zeroed, so
  it tracks the hand motion alone, whatever object the scene holds.
- `ResidualActor`: the residual policy. A `TactileTCNActor` whose MLP input is its own encoding plus the frozen
  imitator's action `a_base` (ManipTrans concatenates it too), and whose mean action is
  a_base + `residual_gain` · residual (`ResidualHead`). The residual head starts near zero (the actor's 0.01-scaled
  last layer, as ManipTrans' glorot gain 0.01), so the untrained residual policy is the imitator. The imitator's
  weights come from its run's checkpoint, are frozen (no gradient, no normaliser updates) and are part of the
  residual's state dict, so a residual run's checkpoint is self-contained.

`maniptrans_actor_cfg(actor_cfg, mt, spec)` turns the shared actor entry of `rl.config.rsl_rl_cfg` into either.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
import torch.nn as nn
from tensordict import TensorDict

from dextag.errors import DextagError
from dextag.rl.models import TactileTCNActor
from dextag.rl.run_dir import CONFIG_FILE, load_checkpoint

IMITATOR_CLASS = "dextag.rl.imitator:ImitatorActor"
RESIDUAL_CLASS = "dextag.rl.imitator:ResidualActor"


def _mask(width: int, hidden: list[int] | tuple[int, ...]) -> torch.Tensor:
    m = torch.ones(width)
    if hidden:
        m[torch.as_tensor(list(hidden), dtype=torch.long)] = 0.0
    return m


class ImitatorActor(TactileTCNActor):
    """`TactileTCNActor` that sees no object: the `hidden_policy` flat columns and `hidden_future` columns of each
    future frame are zeroed before the encoder (training, inference and normaliser statistics alike)."""

    def __init__(self, obs: TensorDict, obs_groups: dict[str, list[str]], obs_set: str, output_dim: int,
                 hidden_policy: list[int] | None = None, hidden_future: list[int] | None = None, **kwargs) -> None:
        super().__init__(obs, obs_groups, obs_set, output_dim, **kwargs)
        flat_dim = sum(obs[g].shape[-1] for g in self.obs_groups)
        self.register_buffer("flat_mask", _mask(flat_dim, hidden_policy or []), persistent=False)
        self.register_buffer("future_mask", _mask(obs[self.future_group].shape[-1], hidden_future or []),
                             persistent=False)

    split_inputs = None  # reads the raw groups (masked): `TeacherRunner` stores them for it

    def _inputs(self, obs: TensorDict) -> tuple[torch.Tensor, torch.Tensor]:
        flat = torch.cat([obs[g] for g in self.obs_groups], dim=-1)
        return flat * self.flat_mask, obs[self.future_group] * self.future_mask

    def get_latent(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        return self.encoder(*self._inputs(obs))

    def update_normalization(self, obs: TensorDict) -> None:
        if self.obs_normalization:
            rest, _, window = self.encoder.split(*self._inputs(obs))
            self.encoder.update_normalization(rest, window)

    def as_jit(self) -> nn.Module:
        raise NotImplementedError("the ManipTrans baseline is evaluated in simulation only (no export)")

    as_onnx = as_jit


class ResidualHead(nn.Module):
    """mean = a_base + gain · mlp(latent), where a_base is the last `action_dim` columns of the latent."""

    def __init__(self, mlp: nn.Module, action_dim: int, gain: float) -> None:
        super().__init__()
        self.mlp, self.action_dim, self.gain = mlp, int(action_dim), float(gain)

    def forward(self, latent: torch.Tensor) -> torch.Tensor:
        out = self.gain * self.mlp(latent)
        base = latent[..., -self.action_dim:]
        return torch.cat([base + out[..., :self.action_dim], out[..., self.action_dim:]], dim=-1)


class ResidualActor(TactileTCNActor):
    """The residual policy over a frozen `ImitatorActor` (see the module docstring)."""

    split_inputs = None  # its imitator reads the raw groups: `TeacherRunner` stores them for it

    def __init__(self, obs: TensorDict, obs_groups: dict[str, list[str]], obs_set: str, output_dim: int,
                 imitator: dict | None = None, imitator_checkpoint: str | None = None, residual_gain: float = 2.0,
                 **kwargs) -> None:
        self._action_dim = int(output_dim)
        super().__init__(obs, obs_groups, obs_set, output_dim, **kwargs)
        if imitator is None:
            raise ValueError("ResidualActor: expected the imitator's actor config, found none")
        base = ImitatorActor(obs, obs_groups, obs_set, output_dim, **imitator)
        if imitator_checkpoint is not None:
            state = load_checkpoint(Path(imitator_checkpoint), map_location="cpu")
            base.load_state_dict(state["actor_state_dict"], strict=True)
        for p in base.parameters():
            p.requires_grad_(False)
        self.imitator = base.eval()
        self.mlp = ResidualHead(self.mlp, output_dim, residual_gain)

    def _get_latent_dim(self) -> int:
        return super()._get_latent_dim() + self._action_dim  # the residual MLP also reads the imitator's action

    def train(self, mode: bool = True):  # the imitator stays in eval mode (ManipTrans freezes it, BN stats included)
        super().train(mode)
        self.imitator.eval()
        return self

    def base_action(self, obs: TensorDict) -> torch.Tensor:
        """(N, A) the frozen imitator's mean action."""
        with torch.no_grad():
            return self.imitator(obs)

    def get_latent(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        return torch.cat([super().get_latent(obs, masks, hidden_state), self.base_action(obs)], dim=-1)

    def as_jit(self) -> nn.Module:
        raise NotImplementedError("the ManipTrans baseline is evaluated in simulation only (no export)")

    as_onnx = as_jit


def imitator_checkpoint(run: str | Path) -> Path:
    """The last checkpoint of an imitator run (a clear error if it is not one)."""
    run = Path(run)
    path = run / "checkpoints" / "last.pt"
    if not path.exists():
        raise DextagError(f"{run}: expected a trained imitator run (checkpoints/last.pt), found none")
    return path


def imitator_actor_entry(run: str | Path) -> dict:
    """The actor entry of an imitator run's saved rsl_rl config (its kwargs, class name dropped)."""
    path = Path(run) / CONFIG_FILE
    try:
        actor = dict(json.loads(path.read_text())["rsl_rl"]["actor"])
    except (OSError, KeyError, TypeError, json.JSONDecodeError) as err:
        raise DextagError(f"{path}: expected the config of a ManipTrans imitator run, found {err!r}") from None
    if actor.pop("class_name", None) != IMITATOR_CLASS:
        raise DextagError(f"{path}:rsl_rl.actor.class_name: expected {IMITATOR_CLASS!r} (a --maniptrans.stage imitator "
                          "run)")
    return actor


def maniptrans_actor_cfg(actor: dict, stage: str, imitator_run: str | None, residual_gain: float,
                         hidden: tuple[list[int], list[int]]) -> dict:
    """rsl_rl's actor entry for a ManipTrans stage, from the shared entry `actor`: the imitator (object inputs hidden)
    or the residual over the imitator of `imitator_run` (None: the shared actor, no imitator)."""
    if stage == "imitator":
        return {**actor, "class_name": IMITATOR_CLASS, "hidden_policy": hidden[0], "hidden_future": hidden[1]}
    if imitator_run is None:
        return actor
    return {**actor, "class_name": RESIDUAL_CLASS, "imitator": imitator_actor_entry(imitator_run),
            "imitator_checkpoint": str(imitator_checkpoint(imitator_run)), "residual_gain": residual_gain}

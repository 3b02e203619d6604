"""Teacher networks plugged into rsl-rl-lib 5.5.1 (paper §"Generalizable Retargeter Training").

- `TactileTCNActor`: MLP head over [normalised current observation, t_sim encoding, TCN encoding of the
  16-frame future reference window]. It subclasses rsl_rl's `MLPModel`, so it keeps the Gaussian
  distribution, PPO's normaliser updates and the JIT / ONNX export paths of `OnPolicyRunner`.
- `TactileMLPCritic`: rsl_rl's MLP critic whose tactile slices skip the empirical normaliser.
- `CorrelatedGaussianDistribution`: rsl_rl's Gaussian whose rollout noise is AR(1) over control steps.

Tactile maps are forces in N, mostly exactly 0: an empirical normaliser would blow a rare contact on a
pixel with std ~ 0 up to ~100. They are compressed with `log1p` instead (monotone, 0 -> 0) and left out of
the running mean/std. Which columns of a flat group are tactile is given as `tactile_slices`
(`[[start, stop], ...]` into the concatenated flat groups of the model), derived from `envs.obs` in
`rl.train`.
"""

from __future__ import annotations

import copy
from typing import List, Tuple  # TorchScript reads these in the attribute annotations

import torch
import torch.nn as nn
from rsl_rl.models import MLPModel
from rsl_rl.modules import EmpiricalNormalization, GaussianDistribution, HiddenState
from tensordict import TensorDict


class TCN(nn.Module):
    """Temporal convolutional encoder of a reference window.

    Input `(N, K, D)` (K frames of D features, time-ordered), output `(N, latent_dim)`. Dilated 1-D
    convolutions (dilation 1, 2, 4, ... with 'same' padding) over time, then a linear layer over the
    flattened `(channels, K)` feature map, so the position of an event in the window is kept.
    """

    def __init__(self, in_dim: int, frames: int, channels: int = 128, kernel: int = 3, layers: int = 3,
                 latent_dim: int = 128):
        super().__init__()
        if kernel % 2 != 1:
            raise ValueError(f"TCN kernel must be odd, got {kernel}")
        convs: list[nn.Module] = []
        c_in = in_dim
        for i in range(layers):
            dilation = 2**i
            convs += [nn.Conv1d(c_in, channels, kernel, dilation=dilation, padding=dilation * (kernel - 1) // 2),
                      nn.ELU()]
            c_in = channels
        self.convs = nn.Sequential(*convs)
        self.head = nn.Sequential(nn.Linear(channels * frames, latent_dim), nn.ELU())
        self.latent_dim = latent_dim

    def forward(self, window: torch.Tensor) -> torch.Tensor:
        features = self.convs(window.transpose(1, 2))  # (N, C, K)
        return self.head(features.flatten(1))


# keys of the models' split inputs (`split_inputs`), which `rl.train.TeacherRunner` stores; no env obs group has them
SPLIT_ACTOR = ("_actor_rest", "_actor_tactile", "_actor_window")
SPLIT_CRITIC = ("_critic_rest", "_critic_tactile")


def _columns(flat: torch.Tensor, ranges: list[tuple[int, int]]) -> torch.Tensor:
    """The columns `[start, stop)` of `ranges` of `(..., F)`, in order (a view for one range): contiguous copies,
    much cheaper than a gather along the last dim."""
    if len(ranges) == 0:
        return flat[..., 0:0]
    if len(ranges) == 1:
        return flat[..., ranges[0][0]:ranges[0][1]]
    parts: list[torch.Tensor] = []
    for r in ranges:
        parts.append(flat[..., r[0]:r[1]])
    return torch.cat(parts, dim=-1)


def _split_columns(flat: torch.Tensor, keep: list[tuple[int, int]],
                   tactile: list[tuple[int, int]]) -> tuple[torch.Tensor, torch.Tensor]:
    """Split `(..., F)` into (non-tactile columns, log1p of tactile columns), both given as column ranges."""
    return _columns(flat, keep), torch.log1p(_columns(flat, tactile).clamp_min(0.0))


def _column_ranges(total: int, slices: list[list[int]] | None) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """Column ranges (non-tactile, tactile) of a flat vector of `total` columns, each ascending and merged."""
    mask = [False] * total
    for start, stop in slices or []:
        if not 0 <= start < stop <= total:
            raise ValueError(f"tactile slice [{start}, {stop}) outside the flat observation of {total} columns")
        mask[start:stop] = [True] * (stop - start)
    runs: dict[bool, list[tuple[int, int]]] = {False: [], True: []}
    start = 0
    for i in range(1, total + 1):
        if i == total or mask[i] != mask[start]:
            runs[mask[start]].append((start, i))
            start = i
    return runs[False], runs[True]


def _width(ranges: list[tuple[int, int]]) -> int:
    return sum(stop - start for start, stop in ranges)


def _flat(obs: TensorDict, groups: list[str]) -> torch.Tensor:
    """The flat groups side by side (the group itself, not a copy, when there is one)."""
    return obs[groups[0]] if len(groups) == 1 else torch.cat([obs[g] for g in groups], dim=-1)


class ActorEncoder(nn.Module):
    """Everything of the actor before its MLP head: `(flat (N,F), future (N,K,D)) -> latent (N, L)`.

    Shared verbatim by training, JIT and ONNX export, so the exported policy is the trained one.
    """

    def __init__(self, flat_dim: int, future_shape: tuple[int, int], tactile_slices: list[list[int]] | None,
                 tactile_hidden: int, tactile_latent: int, tcn_channels: int, tcn_kernel: int, tcn_layers: int,
                 tcn_latent: int, normalize: bool):
        super().__init__()
        self.keep_ranges, self.tactile_ranges = _column_ranges(flat_dim, tactile_slices)
        keep, tactile = _width(self.keep_ranges), _width(self.tactile_ranges)
        frames, feat = future_shape
        self.future_shape = (int(frames), int(feat))
        self.obs_normalizer = EmpiricalNormalization(keep) if normalize else nn.Identity()
        self.future_normalizer = EmpiricalNormalization(feat) if normalize else nn.Identity()
        self.has_tactile = tactile > 0
        self.tactile_encoder = (
            nn.Sequential(nn.Linear(tactile, tactile_hidden), nn.ELU(), nn.Linear(tactile_hidden, tactile_latent),
                          nn.ELU())
            if self.has_tactile else nn.Identity()
        )
        self.tcn = TCN(feat, frames, tcn_channels, tcn_kernel, tcn_layers, tcn_latent)
        self.latent_dim = keep + (tactile_latent if self.has_tactile else 0) + tcn_latent

    def forward(self, flat: torch.Tensor, future: torch.Tensor) -> torch.Tensor:
        rest, tactile, window = self.split(flat, future)
        return self.encode(rest, tactile, window)

    def split(self, flat: torch.Tensor, future: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The part that depends on nothing learned: (non-tactile columns, log1p tactile columns, window)."""
        rest, tactile = _split_columns(flat, self.keep_ranges, self.tactile_ranges)
        return rest, tactile, future

    def encode(self, rest: torch.Tensor, tactile: torch.Tensor, window: torch.Tensor) -> torch.Tensor:
        """The rest, on `split`'s outputs: normalisers, tactile encoder, TCN."""
        parts = [self.obs_normalizer(rest)]
        if self.has_tactile:
            parts.append(self.tactile_encoder(tactile))
        parts.append(self.tcn(self.future_normalizer(window)))
        return torch.cat(parts, dim=-1)

    @torch.jit.unused
    def update_normalization(self, rest: torch.Tensor, window: torch.Tensor) -> None:
        """Normaliser statistics from `split`'s non-tactile columns and window."""
        if isinstance(self.obs_normalizer, EmpiricalNormalization):
            self.obs_normalizer.update(rest)
            self.future_normalizer.update(window.reshape(-1, window.shape[-1]))


# the column ranges' type for TorchScript (an empty list has none), as objects: `from __future__` makes class-body
# annotations strings, which TorchScript does not read
ActorEncoder.__annotations__.update(keep_ranges=List[Tuple[int, int]], tactile_ranges=List[Tuple[int, int]])


class TactileTCNActor(MLPModel):
    """The retargeter actor: MLP over current obs + t_sim encoder + TCN over the future window.

    Obs set: flat `(N, F)` groups (e.g. `policy`, which holds t_sim) and exactly one window group
    `future_group` of shape `(N, K, D)`. Output: `output_dim` joint-position targets (the PPO actor
    adds rsl_rl's Gaussian distribution through `distribution_cfg`).
    """

    def __init__(self, obs: TensorDict, obs_groups: dict[str, list[str]], obs_set: str, output_dim: int,
                 hidden_dims: tuple[int, ...] | list[int] = (1024, 512, 256), activation: str = "elu",
                 obs_normalization: bool = True, distribution_cfg: dict | None = None,
                 future_group: str = "future", tactile_slices: list[list[int]] | None = None,
                 tactile_hidden: int = 256, tactile_latent: int = 64, tcn_channels: int = 128, tcn_kernel: int = 3,
                 tcn_layers: int = 3, tcn_latent: int = 128) -> None:
        self.future_group = future_group
        groups = obs_groups[obs_set]
        if future_group not in groups:
            raise ValueError(f"actor obs set {obs_set!r} must contain the window group {future_group!r}, got {groups}")
        future_shape = tuple(obs[future_group].shape[1:])
        if len(future_shape) != 2:
            raise ValueError(f"window group {future_group!r} must be (N, K, D), got {tuple(obs[future_group].shape)}")
        flat_groups = [g for g in groups if g != future_group]
        flat_dim = sum(obs[g].shape[-1] for g in flat_groups)
        encoder = ActorEncoder(flat_dim, future_shape, tactile_slices, tactile_hidden, tactile_latent, tcn_channels,
                               tcn_kernel, tcn_layers, tcn_latent, obs_normalization)
        self._encoder_latent_dim = encoder.latent_dim
        super().__init__(obs, {obs_set: flat_groups}, obs_set, output_dim, hidden_dims, activation,
                         obs_normalization=False, distribution_cfg=distribution_cfg)
        self.obs_normalization = obs_normalization
        self.encoder = encoder
        # near-zero initial mean action: in residual mode the untrained policy replays the reference,
        # in absolute mode it commands mid-range joints (the std part of the head is rsl_rl's)
        last = [m for m in self.mlp.modules() if isinstance(m, nn.Linear)][-1]
        with torch.no_grad():
            last.weight[:output_dim].mul_(0.01)
            last.bias[:output_dim].zero_()

    def _get_latent_dim(self) -> int:
        return self._encoder_latent_dim

    def get_latent(self, obs: TensorDict, masks: torch.Tensor | None = None,
                   hidden_state: HiddenState = None) -> torch.Tensor:
        return self.encoder.encode(*self._split(obs))

    def split_inputs(self, obs: TensorDict) -> dict[str, torch.Tensor]:
        """What the encoder reads of the env's `obs` before anything learned (column split, log1p): the form
        `TeacherRunner` stores, so a PPO update does not redo it per minibatch and epoch; `obs` may hold it."""
        return dict(zip(SPLIT_ACTOR, self._split(obs)))

    def _split(self, obs: TensorDict) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        if SPLIT_ACTOR[0] in obs.keys():
            return obs[SPLIT_ACTOR[0]], obs[SPLIT_ACTOR[1]], obs[SPLIT_ACTOR[2]]
        return self.encoder.split(_flat(obs, self.obs_groups), obs[self.future_group])

    def update_normalization(self, obs: TensorDict) -> None:
        if self.obs_normalization:
            rest, _, window = self._split(obs)
            self.encoder.update_normalization(rest, window)

    def as_jit(self) -> nn.Module:
        return _ExportActor(self)

    def as_onnx(self, verbose: bool = False) -> nn.Module:
        return _ExportActor(self)


class _ExportActor(nn.Module):
    """Deterministic copy for TorchScript and ONNX: `forward(obs (N,F) flat groups concatenated, future (N,K,D))`."""

    is_recurrent: bool = False

    def __init__(self, model: TactileTCNActor) -> None:
        super().__init__()
        self.encoder = copy.deepcopy(model.encoder)
        self.mlp = copy.deepcopy(model.mlp)
        self.deterministic_output = (model.distribution.as_deterministic_output_module()
                                     if model.distribution is not None else nn.Identity())
        self.flat_dim = int(model.obs_dim)
        self.frames, self.future_dim = model.encoder.future_shape
        self.future_name = model.future_group

    def forward(self, obs: torch.Tensor, future: torch.Tensor) -> torch.Tensor:
        return self.deterministic_output(self.mlp(self.encoder(obs, future)))

    @torch.jit.export
    def reset(self) -> None:
        pass

    def get_dummy_inputs(self) -> tuple[torch.Tensor, torch.Tensor]:
        return torch.zeros(1, self.flat_dim), torch.zeros(1, self.frames, self.future_dim)

    @property
    def input_names(self) -> list[str]:
        return ["obs", self.future_name]

    @property
    def output_names(self) -> list[str]:
        return ["actions"]


class TactileMLPCritic(MLPModel):
    """rsl_rl's MLP critic, with `tactile_slices` of its flat input log1p-compressed instead of normalised.

    `tactile_latent > 0`: each tactile slice (a 24x32 map: t_sim, t_ref) goes through one shared small encoder
    (`tactile_hidden` -> `tactile_latent`) before the MLP, instead of entering its first layer raw; the maps are
    most of the critic's input, so this is most of its cost (measured in `dextag bench ppo`)."""

    def __init__(self, obs: TensorDict, obs_groups: dict[str, list[str]], obs_set: str, output_dim: int,
                 hidden_dims: tuple[int, ...] | list[int] = (512, 512, 256), activation: str = "elu",
                 obs_normalization: bool = True, distribution_cfg: dict | None = None,
                 tactile_slices: list[list[int]] | None = None, tactile_hidden: int = 64,
                 tactile_latent: int = 0) -> None:
        flat_dim = sum(obs[g].shape[-1] for g in obs_groups[obs_set])
        keep_ranges, tactile_ranges = _column_ranges(flat_dim, tactile_slices)
        keep, tactile = _width(keep_ranges), _width(tactile_ranges)
        widths = {stop - start for start, stop in tactile_slices or []}
        if tactile_latent > 0 and len(widths) > 1:
            raise ValueError(f"critic tactile encoder: expected tactile slices of one width, found {sorted(widths)}")
        self._maps = len(tactile_slices or []) if tactile_latent > 0 else 0
        self._latent_dim = keep + (self._maps * tactile_latent if self._maps else tactile)
        super().__init__(obs, obs_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization=False,
                         distribution_cfg=distribution_cfg)
        self.keep_ranges, self.tactile_ranges = keep_ranges, tactile_ranges
        self.obs_normalization = obs_normalization
        self.obs_normalizer = EmpiricalNormalization(keep) if obs_normalization else nn.Identity()
        self.tactile_encoder = (nn.Sequential(nn.Linear(widths.pop(), tactile_hidden), nn.ELU(),
                                              nn.Linear(tactile_hidden, tactile_latent), nn.ELU())
                                if self._maps else nn.Identity())

    def _get_latent_dim(self) -> int:
        return self._latent_dim

    def get_latent(self, obs: TensorDict, masks: torch.Tensor | None = None,
                   hidden_state: HiddenState = None) -> torch.Tensor:
        rest, tactile = self._split(obs)
        if self._maps:  # (N, maps * P) -> one encoding per map
            tactile = self.tactile_encoder(tactile.reshape(tactile.shape[0], self._maps, -1)).flatten(1)
        # column order changes (tactile last) but is fixed, which is all the MLP needs
        return torch.cat([self.obs_normalizer(rest), tactile], dim=-1)

    def split_inputs(self, obs: TensorDict) -> dict[str, torch.Tensor]:
        """(non-tactile columns, log1p tactile columns) of the env's `obs`: as `TactileTCNActor.split_inputs`."""
        return dict(zip(SPLIT_CRITIC, self._split(obs)))

    def _split(self, obs: TensorDict) -> tuple[torch.Tensor, torch.Tensor]:
        if SPLIT_CRITIC[0] in obs.keys():
            return obs[SPLIT_CRITIC[0]], obs[SPLIT_CRITIC[1]]
        return _split_columns(_flat(obs, self.obs_groups), self.keep_ranges, self.tactile_ranges)

    def update_normalization(self, obs: TensorDict) -> None:
        if self.obs_normalization:
            self.obs_normalizer.update(self._split(obs)[0])


def parameter_count(module: nn.Module) -> int:
    """Number of trainable parameters (the distribution's std included)."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


class CorrelatedGaussianDistribution(GaussianDistribution):
    """rsl_rl's diagonal Gaussian whose rollout samples carry AR(1) noise: eps_t = c eps_{t-1} + sqrt(1 - c^2) eta_t.

    Why: white noise at the 20 Hz control rate is filtered out by the PD servos and the arm's inertia, so it
    rarely tries a sustained change such as a firmer grip for the ~1 s a lift takes. Each sample's marginal stays
    N(mean, std^2), and PPO keeps using the per-step marginal likelihood (as colored-noise exploration
    does in practice), so `correlation` 0 is exactly rsl_rl's Gaussian. The noise state is kept only for
    rollout batches (inference mode, one row per env); PPO's update calls draw white noise and leave it alone.
    """

    def __init__(self, output_dim: int, init_std: float = 1.0, correlation: float = 0.0, **kwargs) -> None:
        if not 0.0 <= correlation < 1.0:
            raise ValueError(f"correlation: expected 0 <= c < 1, found {correlation}")
        super().__init__(output_dim, init_std=init_std, **kwargs)
        self.correlation = float(correlation)
        self._eps: torch.Tensor | None = None

    def sample(self) -> torch.Tensor:
        dist = self._distribution
        fresh = torch.randn_like(dist.mean)
        if self.correlation == 0.0 or not torch.is_inference_mode_enabled():
            return dist.mean + dist.stddev * fresh
        c = self.correlation
        if self._eps is None or self._eps.shape != fresh.shape:
            self._eps = fresh  # stationary from the first step
        else:
            self._eps = c * self._eps + (1.0 - c * c) ** 0.5 * fresh
        return dist.mean + dist.stddev * self._eps

"""Pose measurement models: EMF fingertips (white noise + slow drift), the wrist tracker (noise + a constant
mount-calibration error), the object pose estimator (jitter, bias, outliers, lost frames).

Levels `clean | low | paper | high` scale one set of magnitudes (`paper` = what the paper's rig suggests:
reference fingertips "can remain separated from the object during pickup", i.e. errors of the order of the
20 mm geometric contact threshold). All functions are pure: arrays in, arrays out, `rng` for randomness.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch

from dextag.errors import DextagError
from dextag.geometry import axis_angle_to_quat, quat_mul, quat_normalize

NOISE_LEVELS = ("clean", "low", "paper", "high")


@dataclass(frozen=True)
class NoiseConfig:
    """Magnitudes at `paper` level (m, rad, rates as fractions of frames)."""

    emf_white: float = 0.002  # m, per fingertip sample
    emf_drift: float = 0.010  # m, RMS of the slow drift per fingertip (wrist frame)
    emf_rot: float = 0.04  # rad, fingertip orientation noise
    tracker_white: float = 0.0015  # m
    tracker_rot: float = 0.01  # rad
    wrist_bias: float = 0.006  # m, constant error of the controller-to-wrist transform
    wrist_rot_bias: float = 0.03  # rad
    obj_jitter: float = 0.003  # m
    obj_rot_jitter: float = 0.03  # rad
    obj_bias: float = 0.008  # m, constant estimator bias (per demo)
    obj_rot_bias: float = 0.05  # rad
    obj_outlier_rate: float = 0.02  # fraction of camera frames
    obj_outlier_size: float = 0.04  # m
    obj_lost_rate: float = 0.03  # fraction of camera frames, in bursts of <= 3 frames
    glove_noise: float = 1.0  # x GloveConfig noise

    def scaled(self, k: float) -> "NoiseConfig":
        fields = {f: getattr(self, f) * k for f in self.__dataclass_fields__}
        return replace(self, **fields)


def noise_config(level: str) -> NoiseConfig:
    scale = {"clean": 0.0, "low": 0.4, "paper": 1.0, "high": 2.0}
    if level not in scale:
        raise DextagError(f"--noise: expected one of {', '.join(NOISE_LEVELS)}, found {level!r}")
    return NoiseConfig().scaled(scale[level])


def smooth_drift(t: np.ndarray, shape: tuple[int, ...], rms: float, rng: np.random.Generator) -> np.ndarray:
    """A slow random process (len(t), *shape): 3 sinusoids of 0.03-0.3 Hz per component, given RMS."""
    out = np.zeros((len(t),) + shape)
    if rms <= 0:
        return out
    for _ in range(3):
        f = rng.uniform(0.03, 0.3, shape)
        ph = rng.uniform(0, 2 * np.pi, shape)
        out += np.sin(2 * np.pi * f[None] * t.reshape((-1,) + (1,) * len(shape)) + ph[None])
    return out * rms / np.sqrt(1.5)


def perturb_quat(q: np.ndarray, sigma: float | np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Rotate unit quats (...,4) wxyz by random small rotations of std `sigma` rad per axis."""
    aa = rng.normal(0.0, 1.0, q.shape[:-1] + (3,)) * np.asarray(sigma)[..., None] if np.ndim(sigma) else \
        rng.normal(0.0, sigma, q.shape[:-1] + (3,))
    return quat_normalize(quat_mul(axis_angle_to_quat(torch.as_tensor(aa)), torch.as_tensor(q))).numpy()


def fingertips(t: np.ndarray, pos: np.ndarray, quat: np.ndarray, cfg: NoiseConfig, rng: np.random.Generator):
    """EMF fingertip measurement (n,5,3), (n,5,4): truth + drift + white noise."""
    # EMF field distortion moves all fingertips alike (common mode, 80 %) plus a per-finger part
    drift = (0.8 * smooth_drift(t, (1, 3), cfg.emf_drift, rng) + 0.6 * smooth_drift(t, (5, 3), cfg.emf_drift, rng))
    return pos + drift + rng.normal(0.0, cfg.emf_white, pos.shape), perturb_quat(quat, cfg.emf_rot, rng)


def tracker(pos: np.ndarray, quat: np.ndarray, cfg: NoiseConfig, rng: np.random.Generator):
    """Controller pose measurement (n,3), (n,4): truth + white noise (the mount bias is applied by the caller)."""
    return pos + rng.normal(0.0, cfg.tracker_white, pos.shape), perturb_quat(quat, cfg.tracker_rot, rng)


def object_estimate(pos: np.ndarray, quat: np.ndarray, cfg: NoiseConfig, rng: np.random.Generator):
    """Object pose estimator output: (pos (n,3), quat (n,4), confidence (n,), lost (n,) bool).

    A constant bias (per demo, in the world frame) + jitter; outlier frames jump by `obj_outlier_size`
    (with ordinary confidence: the estimator does not know); lost frames come in bursts of 1-3.
    """
    n = len(pos)
    bias = rng.normal(0.0, 1.0, 3)
    bias = bias / max(np.linalg.norm(bias), 1e-9) * cfg.obj_bias
    p = pos + bias + rng.normal(0.0, cfg.obj_jitter, pos.shape)
    rot_bias = perturb_quat(np.array([1.0, 0, 0, 0]), cfg.obj_rot_bias, rng)
    q = quat_mul(torch.as_tensor(rot_bias).expand(n, 4), torch.as_tensor(quat)).numpy()
    q = perturb_quat(q, cfg.obj_rot_jitter, rng)
    outlier = rng.uniform(size=n) < cfg.obj_outlier_rate
    jump = rng.normal(0.0, 1.0, (n, 3))
    jump = jump / np.linalg.norm(jump, axis=1, keepdims=True) * cfg.obj_outlier_size
    p[outlier] += jump[outlier]
    conf = np.clip(rng.normal(0.9, 0.05, n), 0.6, 1.0)
    lost = np.zeros(n, bool)
    n_bursts = rng.binomial(n, cfg.obj_lost_rate / 2.0) if cfg.obj_lost_rate > 0 else 0
    for start in rng.integers(1, max(n - 4, 2), size=n_bursts):
        if lost[max(start - 4, 0):start + 6].any():  # keep bursts apart: a merged gap would split the demo
            continue
        lost[start:start + int(rng.integers(1, 4))] = True
    lost[0] = lost[-1] = False  # the importer needs valid ends to bracket
    return p, q, conf, lost

"""Tactile-map processing and the two tactile rewards of the paper (pure, batched torch).

Every function takes maps as `(…, 24, 32)` or flattened `(…, 768)` (row-major) and returns the same
layout it was given (or a per-map value `(…,)`). Leading dims are arbitrary (usually `(N,)`).

Formulas (paper §Tactile-map similarity / Tactile-gated fingertip proximity):
    N(x)_p   = sqrt(clip(x_p / max(1, max_q x_q), 0, 1))                  `normalize_map`
    G_σ ⋆ x  = 3×3 Gaussian (σ = 1.0, weights sum to 1), zero padding     `blur_map`
    E        = mean_p |G⋆N(sim) − G⋆N(ref)|   (mean over the 768 pixels)  `similarity_error`
    r_tac    = exp(−k_tac · E),  k_tac = 4.0                               `similarity_reward`
    g_i      = 1[max_{p ∈ P_i} ref_p > 0]                                  `fingertip_gates`
    r_prox   = Σ_i g_i · exp(−k_prox · max(d_i, 0)),  k_prox = 50 /m       `proximity_reward`
    geometric gate (Geom-gated ablation): g_i = 1[d_i^ref < 20 mm]         `geometric_gates`
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor

from dextag.constants import (
    BLUR_SIGMA,
    BLUR_SIZE,
    GEOM_GATE_DISTANCE,
    K_PROX,
    K_TAC,
    N_FINGERS,
    NORM_FLOOR,
    NORM_GAMMA,
    TACTILE_COLS,
    TACTILE_PIXELS,
    TACTILE_ROWS,
)
from dextag.glove.layout import load_layout

MAP_SHAPE = (TACTILE_ROWS, TACTILE_COLS)


def _flat(x: Tensor) -> tuple[Tensor, bool]:
    """(…, 24, 32) or (…, 768) -> ((…, 768), was_2d)."""
    if x.shape[-2:] == MAP_SHAPE:
        return x.reshape(*x.shape[:-2], TACTILE_PIXELS), True
    if x.shape[-1:] == (TACTILE_PIXELS,):
        return x, False
    raise ValueError(f"tactile map: expected shape (..., 24, 32) or (..., 768), found {tuple(x.shape)}")


def _restore(flat: Tensor, was_2d: bool) -> Tensor:
    return flat.reshape(*flat.shape[:-1], *MAP_SHAPE) if was_2d else flat


def normalize_map(x: Tensor, floor: float = NORM_FLOOR, gamma: float = NORM_GAMMA) -> Tensor:
    """Peak normalisation with a floor and gamma correction: sqrt(clip(x / max(1, max x), 0, 1)).

    x: (…, 24, 32) or (…, 768), any non-negative unit (N for the simulator, raw counts for the glove).
    Each map is divided by its own peak, but never by less than `floor` (so a weak or empty map is not
    amplified, and an all-zero map stays zero). Returns the same shape, values in [0, 1].
    """
    flat, was_2d = _flat(x)
    if not flat.is_floating_point():
        flat = flat.float()
    inv_peak = flat.amax(dim=-1, keepdim=True).clamp_min(floor).reciprocal_()
    out = (flat * inv_peak).clamp_(0.0, 1.0)
    out = out.sqrt_() if gamma == 0.5 else out.pow_(gamma)
    return _restore(out, was_2d)


def gaussian_kernel(sigma: float = BLUR_SIGMA, size: int = BLUR_SIZE, dtype=torch.float32) -> Tensor:
    """(size, size) Gaussian weights exp(−(dx²+dy²)/(2σ²)), normalised to sum 1."""
    if sigma <= 0 or size % 2 != 1:
        raise ValueError(f"gaussian_kernel: expected sigma > 0 and an odd size, found sigma={sigma}, size={size}")
    r = torch.arange(size, dtype=torch.float64) - size // 2
    g = torch.exp(-(r[:, None] ** 2 + r[None, :] ** 2) / (2.0 * sigma * sigma))
    return (g / g.sum()).to(dtype)


def _kernel_1d(sigma: float, size: int) -> list[float]:
    """The normalised 1-D Gaussian whose outer product is `gaussian_kernel` (the 2-D weights factorise)."""
    r = [i - size // 2 for i in range(size)]
    w = [math.exp(-(d * d) / (2.0 * sigma * sigma)) for d in r]
    total = sum(w)
    return [x / total for x in w]


def _blur_rows_cols(img: Tensor, k: list[float]) -> Tensor:
    """Separable zero-padded blur of (…, 24, 32) by the 1-D kernel k (two passes of shifted in-place adds)."""
    h = len(k) // 2
    for dim in (-1, -2):
        out = img * k[h]
        n = img.shape[dim]
        for off in range(1, h + 1):
            w = k[h + off]  # symmetric kernel: k[h - off] == k[h + off]
            out.narrow(dim, off, n - off).add_(img.narrow(dim, 0, n - off), alpha=w)
            out.narrow(dim, 0, n - off).add_(img.narrow(dim, off, n - off), alpha=w)
        img = out
    return img


def blur_map(x: Tensor, sigma: float = BLUR_SIGMA, size: int = BLUR_SIZE) -> Tensor:
    """3×3 Gaussian smoothing G_σ ⋆ x with zero padding (the map's outside reads 0).

    x: (…, 24, 32) or (…, 768). Returns the same shape. The kernel sums to 1, so interior mass is kept and
    cells at the border lose the weight that falls outside the map. Computed as two 1-D passes of shifted
    adds (the Gaussian is separable), several times faster than a 1-channel conv2d on CPU.
    """
    if sigma <= 0 or size % 2 != 1:
        raise ValueError(f"blur_map: expected sigma > 0 and an odd size, found sigma={sigma}, size={size}")
    flat, was_2d = _flat(x)
    img = flat.reshape(*flat.shape[:-1], *MAP_SHAPE)
    if not img.is_floating_point():
        img = img.float()
    img = _blur_rows_cols(img, _kernel_1d(sigma, size))
    return _restore(img.reshape(*flat.shape[:-1], TACTILE_PIXELS), was_2d)


def similarity_error(sim: Tensor, ref: Tensor, sigma: float = BLUR_SIGMA) -> Tensor:
    """E_tac = L1 between the blurred normalised maps, reduced by the MEAN over the 768 pixels.

    sim, ref: (…, 24, 32) or (…, 768) (any mix of the two layouts, broadcastable leading dims).
    Returns (…,) in [0, 1]. The blur is linear, so G⋆N(sim) − G⋆N(ref) is computed as G⋆(N(sim) − N(ref)).
    """
    diff = normalize_map(_flat(sim)[0]) - normalize_map(_flat(ref)[0])
    return blur_map(diff, sigma).abs_().mean(dim=-1)


def similarity_reward(sim: Tensor, ref: Tensor, k: float = K_TAC, sigma: float = BLUR_SIGMA) -> Tensor:
    """r_tac = exp(−k · E_tac) with E_tac from `similarity_error` (mean over 768 pixels). Returns (…,) in (0, 1]."""
    return torch.exp(-k * similarity_error(sim, ref, sigma))


# --- fingertip gates -------------------------------------------------------------------------------

_GATE_INDEX: dict[tuple, tuple[Any, Tensor]] = {}


def _fingertip_pixel_sets(layout: Any) -> list[np.ndarray]:
    if layout is None:
        layout = load_layout()
    sets = getattr(layout, "fingertip_pixels", layout)
    if not isinstance(sets, Sequence) or len(sets) != N_FINGERS:
        raise ValueError(f"fingertip_gates: expected {N_FINGERS} fingertip pixel sets, found {type(sets).__name__}")
    out = []
    for i, s in enumerate(sets):
        a = np.asarray(s, dtype=np.int64).reshape(-1)
        if a.size == 0 or a.min() < 0 or a.max() >= TACTILE_PIXELS:
            raise ValueError(f"fingertip_gates: fingertip {i + 1} pixel set must be non-empty flat indices in "
                             f"[0, {TACTILE_PIXELS}), found {a.size} indices")
        out.append(a)
    return out


def fingertip_index(layout: Any = None, device: torch.device | str = "cpu") -> Tensor:
    """(5, M) long: each fingertip's flat pixel indices, padded by repeating its first index (max unchanged).

    `layout`: a `GloveLayout` (uses `.fingertip_pixels`), a sequence of 5 index arrays, or None for the
    packaged default layout. Cached per layout object and device (the env calls this every step).
    """
    key = ("default" if layout is None else id(layout), str(device))
    hit = _GATE_INDEX.get(key)
    if hit is not None and (layout is None or hit[0] is layout):
        return hit[1]
    sets = _fingertip_pixel_sets(layout)
    m = max(len(s) for s in sets)
    padded = np.stack([np.concatenate([s, np.full(m - len(s), s[0])]) for s in sets])
    idx = torch.as_tensor(padded, device=device)
    _GATE_INDEX[key] = (layout, idx)  # holding the layout keeps its id unique while cached
    return idx


def fingertip_gates(ref: Tensor, layout: Any = None) -> Tensor:
    """g_i = 1[max over the fingertip's pixel set P_i of the reference map > 0].

    ref: (…, 24, 32) or (…, 768) reference (background-corrected) tactile map. Returns (…, 5) bool,
    thumb → little.
    """
    flat, _ = _flat(ref)
    idx = fingertip_index(layout, flat.device)  # (5, M)
    vals = flat[..., idx.reshape(-1)].reshape(*flat.shape[:-1], *idx.shape)  # (…, 5, M)
    return vals.amax(dim=-1) > 0


def proximity_reward(dist: Tensor, gates: Tensor, k: float = K_PROX) -> Tensor:
    """r_prox = Σ_i g_i · exp(−k · max(d_i, 0)).

    dist: (…, 5) signed fingertip–object distance in metres (negative = penetrating, which counts as 0).
    gates: (…, 5) bool or {0,1} float. Returns (…,) in [0, 5].
    """
    if dist.shape[-1] != N_FINGERS or gates.shape[-1] != N_FINGERS:
        raise ValueError(f"proximity_reward: expected (..., 5) dist and gates, found {tuple(dist.shape)}, "
                         f"{tuple(gates.shape)}")
    g = gates.to(dist.dtype) if dist.is_floating_point() else gates.float()
    return (g * torch.exp(-k * dist.clamp_min(0.0))).sum(dim=-1)


def geometric_gates(ref_dist: Tensor, threshold: float = GEOM_GATE_DISTANCE) -> Tensor:
    """Geometry-derived contact label (Geom-gated ablation): 1[reference fingertip–object distance < threshold].

    ref_dist: (…, 5) m. Returns (…, 5) bool.
    """
    return ref_dist < threshold


__all__ = [
    "normalize_map",
    "blur_map",
    "gaussian_kernel",
    "similarity_error",
    "similarity_reward",
    "fingertip_index",
    "fingertip_gates",
    "proximity_reward",
    "geometric_gates",
    "MAP_SHAPE",
]

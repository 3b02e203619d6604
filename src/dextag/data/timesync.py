"""Resample device streams onto one clock: linear for vectors/maps, slerp for rotations, gap detection.

A stream is its valid samples `(t (n,), values (n,…))` on the common clock (device stamp + offset).
For each output time the bracketing valid samples are found (`bracket`); an output time is *covered*
when it lies between two valid samples at most `max_gap` s apart (or on a sample). Uncovered times are
gaps: the importer splits or reports them; they are never filled silently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from dextag import geometry
from dextag.errors import DextagError


@dataclass(frozen=True)
class Bracket:
    """For output times t_out (T,): indices of the valid samples before/after, weight, coverage."""

    prev: np.ndarray  # (T,) int index of the last sample <= t
    next: np.ndarray  # (T,) int index of the first sample >= t (== prev on an exact sample)
    weight: np.ndarray  # (T,) in [0,1]: value = (1-w) x[prev] + w x[next]
    span: np.ndarray  # (T,) s, time between the two samples (0 on an exact sample); inf outside the data
    covered: np.ndarray  # (T,) bool, span <= max_gap


def common_clock(start: float, stop: float, fps: float) -> np.ndarray:
    """Times start + k/fps for k = 0.. while <= stop (+1e-9 s tolerance). (T,) s."""
    n = int(np.floor((stop - start) * fps + 1e-9)) + 1 if stop >= start else 0
    return start + np.arange(n) / fps


def sort_unique(t: np.ndarray, *values: np.ndarray) -> tuple[np.ndarray, ...]:
    """Samples in time order; of equal stamps the last one is kept."""
    if len(t) == 0:
        return (t,) + values
    order = np.argsort(t, kind="stable")
    t_sorted = t[order]
    keep = np.append(t_sorted[1:] != t_sorted[:-1], True)
    return (t_sorted[keep],) + tuple(v[order][keep] for v in values)


def bracket(t_src: np.ndarray, t_out: np.ndarray, max_gap: float) -> Bracket:
    """Bracketing samples of sorted unique `t_src` (n,) for `t_out` (T,)."""
    n = len(t_src)
    if n == 0:
        z = np.zeros(len(t_out), int)
        return Bracket(z, z, np.zeros(len(t_out)), np.full(len(t_out), np.inf), np.zeros(len(t_out), bool))
    nxt = np.clip(np.searchsorted(t_src, t_out, side="left"), 0, n - 1)
    prev = np.clip(np.searchsorted(t_src, t_out, side="right") - 1, 0, n - 1)
    exact = t_src[nxt] == t_out
    prev = np.where(exact, nxt, prev)
    span = t_src[nxt] - t_src[prev]
    inside = (t_out >= t_src[0]) & (t_out <= t_src[-1])
    span = np.where(inside, span, np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        weight = np.where(span > 0, (t_out - t_src[prev]) / np.where(span > 0, span, 1.0), 0.0)
    weight = np.where(inside, np.clip(weight, 0.0, 1.0), 0.0)
    return Bracket(prev, nxt, weight, span, inside & (span <= max_gap))


def interp_linear(x: np.ndarray, b: Bracket) -> np.ndarray:
    """Linear interpolation of samples x (n,…) at the bracket's times -> (T,…); exact on samples."""
    w = b.weight.reshape((-1,) + (1,) * (x.ndim - 1))
    lo, hi = x[b.prev], x[b.next]
    out = lo + w * (hi - lo)
    return np.where(w == 0, lo, out).astype(x.dtype, copy=False)


def interp_slerp(q: np.ndarray, b: Bracket) -> np.ndarray:
    """Slerp of unit quaternions q (n,…,4) wxyz at the bracket's times -> (T,…,4) (shortest arc)."""
    a = torch.from_numpy(np.ascontiguousarray(q[b.prev], dtype=np.float64))
    c = torch.from_numpy(np.ascontiguousarray(q[b.next], dtype=np.float64))
    w = torch.from_numpy(b.weight).reshape((-1,) + (1,) * (q.ndim - 2)).expand(a.shape[:-1])
    out = geometry.quat_slerp(a, c, w).numpy()
    exact = (b.weight == 0).reshape((-1,) + (1,) * (q.ndim - 1))
    return np.where(exact, q[b.prev], out)


def interp_nearest(x: np.ndarray, b: Bracket) -> np.ndarray:
    """Nearest sample (labels, flags) at the bracket's times -> (T,…)."""
    return x[np.where(b.weight <= 0.5, b.prev, b.next)]


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs [start, stop) of True in a (T,) bool mask."""
    padded = np.concatenate([[False], mask.astype(bool), [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def filled(b: Bracket, t_src: np.ndarray) -> np.ndarray:
    """(T,) bool: covered frames bridged over missing samples (span > 1.5x the stream's median period)."""
    if len(t_src) < 2:
        return np.zeros(len(b.span), bool)
    period = float(np.median(np.diff(t_src)))
    return b.covered & (b.span > 1.5 * period)


def check_monotonic(t: np.ndarray, where: str) -> None:
    """`DextagError` (one line) when a device clock runs backwards: stamps must not decrease in file order
    (equal stamps are allowed; the last sample of a stamp is kept)."""
    t = np.asarray(t, np.float64)
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = int(back[0])
        raise DextagError(f"{where}: expected stamps that never decrease (a monotonic device clock), found "
                          f"{t[k + 1]:.6g} s after {t[k]:.6g} s at sample {k + 1} ({back.size} such jumps back)")


def covered_intervals(t: np.ndarray, max_gap: float) -> tuple[np.ndarray, np.ndarray]:
    """Runs of sorted unique samples `t` whose steps are at most `max_gap`: (lo (k,), hi (k,)) s. A time is covered
    by the stream (`bracket(...).covered`) exactly when it lies in one of them."""
    if len(t) == 0:
        return np.zeros(0), np.zeros(0)
    cut = np.flatnonzero(np.diff(t) > max_gap)
    return t[np.concatenate([[0], cut + 1])], t[np.concatenate([cut, [len(t) - 1]])]


def intersect_intervals(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]):
    """Intersection of two sorted lists of disjoint closed intervals (lo, hi)."""
    lo, hi, i, j = [], [], 0, 0
    while i < len(a[0]) and j < len(b[0]):
        start, stop = max(a[0][i], b[0][j]), min(a[1][i], b[1][j])
        if start <= stop:
            lo.append(start)
            hi.append(stop)
        if a[1][i] < b[1][j]:
            i += 1
        else:
            j += 1
    return np.asarray(lo, np.float64), np.asarray(hi, np.float64)


def grid_pieces(start: float, fps: float, n: int, lo: np.ndarray, hi: np.ndarray) -> list[tuple[int, int]]:
    """Index runs [a, b) of the clock `start + k / fps` (k < n) that lie inside the intervals (lo, hi); runs that
    touch are merged. Computed from the intervals, never by materialising the whole clock."""
    def time(k: int) -> float:
        return start + k / fps

    pieces: list[tuple[int, int]] = []
    for low, high in zip(lo, hi):
        a = min(max(int(np.ceil((low - start) * fps)) - 1, 0), n)
        while a < n and time(a) < low:
            a += 1
        b = min(max(int(np.floor((high - start) * fps)) + 2, a), n)
        while b > a and time(b - 1) > high:
            b -= 1
        if b > a:
            if pieces and pieces[-1][1] >= a:
                pieces[-1] = (pieces[-1][0], max(b, pieces[-1][1]))
            else:
                pieces.append((a, b))
    return pieces

"""Evaluation metrics and their summaries.

`completion` is the env's Trajectory Completion (re-exported from `dextag.envs.completion`, the one
definition). `mean_std` and `format_pm` give the paper's "mean ± std" cells.
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

from dextag.envs.completion import completion

__all__ = ["completion", "mean_std", "format_pm", "summarize"]


def mean_std(values: Iterable[float]) -> tuple[float, float]:
    """(mean, population std) over the finite values; (nan, nan) when there are none."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if x.size == 0:
        return math.nan, math.nan
    return float(x.mean()), float(x.std())


def format_pm(values: Iterable[float], scale: float = 1.0, digits: int = 1) -> str:
    """`"87.5 ± 4.0"` (values × scale); `"–"` without finite values."""
    mean, std = mean_std(values)
    if math.isnan(mean):
        return "–"
    return f"{mean * scale:.{digits}f} ± {std * scale:.{digits}f}"


def summarize(rows: list[dict],
              keys: tuple[str, ...] = ("completion", "obj", "hand", "agreement", "contact_f1")) -> dict:
    """{key: {"mean", "std"}} over per-reference rows (rows without a key are skipped for it)."""
    out = {}
    for k in keys:
        mean, std = mean_std(r.get(k) for r in rows)
        out[k] = {"mean": mean, "std": std}
    return out

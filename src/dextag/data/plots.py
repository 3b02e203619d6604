"""PNG plots of the data: the glove layout, a demo's tactile strip and its trajectories (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dextag.glove.layout import GloveLayout
from dextag.utils.atomic import atomic_path


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=120, bbox_inches="tight", format="png")
    _pyplot().close(fig)
    return path


def plot_layout(layout: GloveLayout, path: str | Path) -> Path:
    """Draw every region in its own colour, missing cells hatched grey, fingertip sets P_i outlined."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap

    n = len(layout.region_names)
    colours = plt.get_cmap("tab20")(np.arange(n) % 20)
    img = np.ma.masked_less(layout.region_map, 0)
    fig, ax = plt.subplots(figsize=(10, 8))
    ax.set_facecolor("#d0d0d0")
    ax.imshow(img, cmap=ListedColormap(colours), vmin=-0.5, vmax=n - 0.5, interpolation="nearest")
    for i, name in enumerate(layout.region_names):
        rows, cols = np.nonzero(layout.region_map == i)
        if len(rows):
            ax.text(cols.mean(), rows.mean(), name.replace("_", "\n"), ha="center", va="center", fontsize=7)
    for k, pix in enumerate(layout.fingertip_pixels):
        for r, c in zip(*np.unravel_index(pix, layout.valid.shape)):
            ax.add_patch(plt.Rectangle((c - 0.5, r - 0.5), 1, 1, fill=False, edgecolor="black", lw=1.2))
        r, c = np.unravel_index(pix, layout.valid.shape)
        ax.text(c.mean(), r.min() - 0.9, f"P{k + 1}", ha="center", fontsize=8, weight="bold")
    ax.set_xticks(range(0, layout.valid.shape[1], 4))
    ax.set_yticks(range(0, layout.valid.shape[0], 4))
    ax.set_title(f"glove layout {Path(layout.path).name}: {layout.n_valid} cells, grey = no cell, boxes = P1..P5", pad=16)
    return _save(fig, path)


def plot_tactile_strip(demo, layout: GloveLayout, path: str | Path, n_frames: int = 8) -> Path:
    """A strip of `n_frames` corrected tactile maps evenly spaced over the demo (missing cells grey)."""
    plt = _pyplot()
    maps = demo.tactile if demo.tactile is not None else demo.tactile_raw
    if maps is None:
        maps = np.zeros((len(demo.t), *layout.valid.shape), np.float32)
    idx = np.linspace(0, len(demo.t) - 1, min(n_frames, len(demo.t))).round().astype(int)
    vmax = max(float(np.nanmax(maps[idx])) if np.isfinite(maps[idx]).any() else 1.0, 1e-6)
    fig, axes = plt.subplots(1, len(idx), figsize=(2.2 * len(idx), 2.4), squeeze=False)
    for ax, i in zip(axes[0], idx):
        ax.set_facecolor("#d0d0d0")
        im = ax.imshow(np.ma.masked_where(~layout.valid, maps[i]), vmin=0, vmax=vmax, cmap="inferno")
        ax.set_title(f"t={demo.t[i]:.2f}s", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8, label=layout.units)
    fig.suptitle(f"{demo.demo_id}: tactile ({'corrected' if demo.tactile is not None else 'raw'})")
    return _save(fig, path)


def plot_trajectories(demo, path: str | Path) -> Path:
    """Wrist and object position (world) and fingertip positions (wrist frame) over time."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for k, axis in enumerate("xyz"):
        axes[0].plot(demo.t, demo.wrist_pos[:, k], label=f"wrist {axis}")
        axes[1].plot(demo.t, demo.object_pos[:, k], label=f"object {axis}")
    names = ("thumb", "index", "middle", "ring", "little")
    for f in range(demo.fingertip_pos.shape[1]):
        axes[2].plot(demo.t, np.linalg.norm(demo.fingertip_pos[:, f], axis=-1), label=names[f])
    axes[0].set_ylabel("wrist pos (m, world)")
    axes[1].set_ylabel("object pos (m, world)")
    axes[2].set_ylabel("|fingertip| (m, wrist frame)")
    axes[2].set_xlabel("t (s)")
    for ax in axes:
        ax.legend(fontsize=7, ncol=5, loc="upper right")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{demo.demo_id} ({demo.object}, {demo.source})")
    return _save(fig, path)

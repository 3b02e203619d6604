"""A picture of a planned object trajectory: top view of the tool path (pen-down strokes solid,
pen-up travel dashed) and the height over time, coloured by phase."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dextag.data.plots import _pyplot, _save
from dextag.paths.segments import ObjectTrajectory


def plot_trajectory(traj: ObjectTrajectory, path: str | Path, point: np.ndarray | None = None,
                    title: str = "") -> Path:
    """`point` (T,3) m, world: the tracked point (the pen tip); default the object origin.
    Left panel: top view (x, y) for writing, side view (x, z) for trajectories without pen contact."""
    plt = _pyplot()
    p = traj.object_pos if point is None else point
    fig, (ax_xy, ax_z) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [1.3, 1]})
    down = traj.pen_down
    cols = [0, 1] if down.any() else [0, 2]  # writing: top view; swings: side view (x, z)
    up_xy = np.where(down[:, None], np.nan, p[:, cols])
    ax_xy.plot(up_xy[:, 0], up_xy[:, 1], "--", color="0.6", lw=0.8, label="tool up")
    if down.any():
        dn = np.where(down[:, None], p[:, cols], np.nan)
        ax_xy.plot(dn[:, 0], dn[:, 1], "-", color="C0", lw=2.0, label="pen down")
    ax_xy.plot(*p[0, cols], "go", label="start")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_xlabel("x (m, world)")
    ax_xy.set_ylabel("y (m, world)" if cols[1] == 1 else "z (m, world)")
    ax_xy.legend(loc="best", fontsize=8)
    for k, name in enumerate(ObjectTrajectory.PHASES):
        sel = traj.phase == k
        if sel.any():
            ax_z.plot(traj.t[sel], p[sel, 2], ".", ms=2, label=name)
    ax_z.set_xlabel("t (s)")
    ax_z.set_ylabel("z (m)")
    ax_z.legend(loc="best", fontsize=8, markerscale=4)
    fig.suptitle(title or f"{traj.kind}: {len(traj)} frames at {traj.fps:g} Hz")
    return _save(fig, path)


def plot_writing(planned_tip: np.ndarray, written_tips: list[np.ndarray], pen_down: np.ndarray, fps: float,
                 path: str | Path, title: str = "") -> Path:
    """What a pen attempt wrote: top view of the planned strokes (pen-down frames) and each attempt's tip on the
    same frames, dots where it touched the table (within 5 mm of the planned height); the tip heights over time.
    Tips (T,3) m, world."""
    plt = _pyplot()
    fig, (ax_xy, ax_z) = plt.subplots(1, 2, figsize=(12, 4.5), gridspec_kw={"width_ratios": [1.4, 1]})
    down = np.asarray(pen_down, bool)
    ax_xy.plot(*np.where(down[:, None], planned_tip[:, :2], np.nan).T, "-", color="C0", lw=2.5, label="planned")
    for k, tip in enumerate(written_tips):
        n = min(len(tip), len(down))
        on = down[:n] & (np.abs(tip[:n, 2] - planned_tip[:n, 2]) < 0.005)
        ax_xy.plot(*np.where(down[:n, None], tip[:n, :2], np.nan).T, "-", color=f"C{k + 1}", lw=0.8,
                   label=f"attempt {k + 1}, same frames")
        ax_xy.plot(tip[:n][on, 0], tip[:n][on, 1], ".", color=f"C{k + 1}", ms=2.5)
        ax_z.plot(np.arange(n) / fps, 1000 * tip[:n, 2], color=f"C{k + 1}", lw=0.8, label=f"attempt {k + 1}")
    lo, hi = planned_tip[down, :2].min(0) - 0.03, planned_tip[down, :2].max(0) + 0.03  # the letters, not a
    ax_xy.set_xlim(lo[0], hi[0])  # dropped pen rolling away
    ax_xy.set_ylim(lo[1], hi[1])
    ax_xy.set_aspect("equal", adjustable="box")
    ax_xy.set_xlabel("x (m, world)")
    ax_xy.set_ylabel("y (m, world)")
    ax_xy.legend(loc="best", fontsize=8)
    ax_z.plot(np.arange(len(planned_tip)) / fps, 1000 * planned_tip[:, 2], color="C0", lw=1.5, label="planned")
    ax_z.set_ylim(-10, 1000 * float(planned_tip[:, 2].max()) + 20)
    ax_z.set_xlabel("t (s)")
    ax_z.set_ylabel("tip height (mm)")
    ax_z.legend(loc="best", fontsize=8)
    fig.suptitle(title or "planned vs written tip path (dots: tip within 5 mm of the planned height)")
    return _save(fig, path)

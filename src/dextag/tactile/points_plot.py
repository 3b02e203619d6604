"""Pictures of the tactile sample points, coloured by pixel: on the posed scene (`points_overlay`), and on the flat
hand (palmar view) beside the glove map (`plot_points`)."""

from __future__ import annotations

import mujoco
import numpy as np

from dextag.assets.wuji_hand import build_hand
from dextag.constants import TACTILE_COLS, TACTILE_ROWS
from dextag.tactile.points import tactile_points
from dextag.utils.atomic import atomic_path


def pixel_colors(pixel: np.ndarray) -> np.ndarray:
    """(P,) flat pixels -> (P,3) RGB: hue by column, lightness by row, so neighbours are told apart."""
    import matplotlib.colors as mcolors

    row, col = np.divmod(np.asarray(pixel), TACTILE_COLS)
    hue = (col * 7 % TACTILE_COLS) / TACTILE_COLS
    value = 0.55 + 0.45 * ((row * 5 % TACTILE_ROWS) / TACTILE_ROWS)
    return mcolors.hsv_to_rgb(np.stack([hue, np.full_like(hue, 0.85, dtype=float), value], axis=-1))


def tactile_points_world(model: mujoco.MjModel, data: mujoco.MjData, points) -> np.ndarray:
    """(P,3) m world positions of `TactilePoints` on the hand as posed in `data` (after `mj_kinematics`)."""
    out = np.empty_like(points.pos)
    for name in points.body_names:
        sel = points.body == name
        b = model.body(name).id
        out[sel] = data.xpos[b] + points.pos[sel] @ data.xmat[b].reshape(3, 3).T
    return out


def points_overlay(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """The packaged tactile points on the posed scene, coloured by pixel: world positions (P,3) m, rgba (P,4)
    (`assets.render.render_scene(overlay=...)`, `dextag scene show --points`)."""
    pts = tactile_points()
    return tactile_points_world(model, data, pts), np.concatenate([pixel_colors(pts.pixel), np.ones((len(pts), 1))], 1)


def points_in_palm_frame(points, qpos: np.ndarray | None = None) -> np.ndarray:
    """(P,3) m: the points moved by the hand's FK at `qpos (20,)` (default: all zeros), palm frame."""
    model = build_hand().compile()
    data = mujoco.MjData(model)
    data.qpos[:] = 0.0 if qpos is None else qpos
    mujoco.mj_kinematics(model, data)
    return tactile_points_world(model, data, points)


def plot_points(points, layout, path) -> None:
    """Write a PNG: left the points (palmar view, thumb left, fingertips up), right the glove map."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    world = points_in_palm_frame(points)
    colors = pixel_colors(points.pixel)
    fig, (ax_hand, ax_map) = plt.subplots(1, 2, figsize=(12, 6.5), gridspec_kw={"width_ratios": [1.1, 1]})
    order = np.argsort(world[:, 0])  # draw palmar-most points last
    ax_hand.scatter(-world[order, 1] * 1000, world[order, 2] * 1000, c=colors[order], s=10, edgecolors="none")
    ax_hand.set_aspect("equal")
    ax_hand.set_xlabel("-y palm (mm), thumb side left")
    ax_hand.set_ylabel("z palm (mm), towards the fingertips")
    ax_hand.set_title(f"{len(points)} tactile points, flat hand (q = 0), palmar view")
    image = np.full((TACTILE_ROWS, TACTILE_COLS, 3), 0.92)
    fed = np.bincount(points.pixel, minlength=TACTILE_ROWS * TACTILE_COLS).reshape(TACTILE_ROWS, TACTILE_COLS)
    rows, cols = np.nonzero(layout.valid)
    image[rows, cols] = pixel_colors(rows * TACTILE_COLS + cols)
    ax_map.imshow(image, interpolation="nearest")
    for r, c in zip(rows, cols):
        ax_map.text(c, r, str(fed[r, c]), ha="center", va="center", fontsize=5, color="black")
    ax_map.set_title(f"glove map: colour = pixel, number = points feeding it (min {fed[layout.valid].min()})")
    ax_map.set_xlabel("column (0 = thumb side)")
    ax_map.set_ylabel("row (0 = fingertip end)")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=130, format="png")
    plt.close(fig)

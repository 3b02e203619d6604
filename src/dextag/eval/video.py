"""Rollout videos as in the paper's qualitative figure: the scene beside the reference (glove) and the
simulated tactile maps of the same step.

`TactileVideo(env, refs=[0, 3])` is an `eval.rollout` step hook; `.write(folder, fps)` writes one MP4
per recorded reference with mediapy. Rendering: MuJoCo offscreen (`MUJOCO_GL=egl` on a headless box).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from dextag.constants import TACTILE_COLS, TACTILE_ROWS
from dextag.tactile import normalize_map

HEIGHT, WIDTH = 240, 320
MAP_SCALE = HEIGHT // TACTILE_ROWS  # 10 px per taxel -> 240 x 320


def map_image(flat_map: torch.Tensor) -> np.ndarray:
    """(768,) N -> (240, 320, 3) uint8: the paper's normalisation N(x), then the inferno colormap."""
    from matplotlib import colormaps

    x = normalize_map(flat_map.reshape(1, TACTILE_ROWS, TACTILE_COLS).float())[0].cpu().numpy()
    rgb = (colormaps["inferno"](x)[..., :3] * 255).astype(np.uint8)
    return np.repeat(np.repeat(rgb, MAP_SCALE, axis=0), MAP_SCALE, axis=1)


class TactileVideo:
    """Collects `[scene | reference map | simulated map]` frames for the envs in `refs` while they run."""

    def __init__(self, env, refs: list[int]):
        import mujoco

        self.model = env.backend.sim.model
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height=HEIGHT, width=WIDTH)
        self.camera = mujoco.MjvCamera()  # a close view that follows the hand and the object
        self.camera.distance, self.camera.azimuth, self.camera.elevation = 0.7, 150.0, -30.0
        self.refs = list(refs)
        self.frames: dict[int, list[np.ndarray]] = {i: [] for i in self.refs}

    def __call__(self, env, active: torch.Tensor) -> None:
        import mujoco

        qpos = env.state.qpos
        for i in self.refs:
            if not bool(active[i]):
                continue
            self.data.qpos[:] = qpos[i].cpu().numpy()
            mujoco.mj_forward(self.model, self.data)
            self.camera.lookat[:] = 0.5 * (env.state.object_pos[i] + env.state.wrist_pos[i]).cpu().numpy()
            self.renderer.update_scene(self.data, self.camera)
            scene = self.renderer.render()
            ref_map = env.refs.frame(env.ref_idx[i:i + 1], env.t[i:i + 1], names=("tactile",))["tactile"][0]
            self.frames[i].append(np.concatenate([scene, map_image(ref_map), map_image(env.tactile_map[i])], axis=1))

    def write(self, folder: Path, ids: list[str], fps: float) -> list[Path]:
        import shutil

        import mediapy

        if shutil.which("ffmpeg") is None:  # no system ffmpeg: the binary shipped by imageio-ffmpeg
            import imageio_ffmpeg

            mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())

        folder.mkdir(parents=True, exist_ok=True)
        out = []
        for i, frames in self.frames.items():
            if frames:
                path = folder / f"{ids[i]}.mp4"
                mediapy.write_video(path, frames, fps=fps)
                out.append(path)
        self.renderer.close()
        return out

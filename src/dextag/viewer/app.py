"""The viser page: the 3-D scene of one episode, its tactile maps beside it, and the playback controls.

Scene nodes (named so a test or a script can find them): `/world/table`, `/robot/<body>` (the robot and the
object; a human demo draws only `/robot/object`), `/ghost/<body>` (a rollout's reference), `/points/<name>`,
`/lines/<name>`, `/human/wrist`, `/maps/<name>` (the glove maps as images). GUI: the episode picker, a frame
slider, play/pause, speed, step buttons, the current frame's labels and the timeline (a picture).
"""

from __future__ import annotations

import threading
import time

import numpy as np
import torch
import viser

from dextag.eval.video import map_image
from dextag.viewer.bodies import SceneBodies, add_table, scene_model
from dextag.viewer.episodes import Episode, Source

SPEEDS = ("0.25", "0.5", "1", "2", "4")
REDRAW_HZ = 20.0  # playback redraws at most this often, skipping frames at high speed
MAP_SIZE = (0.32, 0.24)  # m, the maps' size in the scene
COLORS = ("#e6550d", "#3182bd", "#31a354", "#756bb1", "#636363", "#fd8d3c", "#6baed6", "#74c476", "#9e9ac8",
          "#969696")


class Viewer:
    def __init__(self, source: Source, host: str = "127.0.0.1", port: int = 8080, first: str | None = None):
        self.source, self.lock = source, threading.RLock()
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        gui = self.server.gui
        self.pick = gui.add_dropdown("demo" if source.kind != "run" else "rollout", source.ids,
                                     initial_value=first or source.ids[0])
        self.info = gui.add_markdown("")
        self.slider = gui.add_slider("frame", min=0, max=1, step=1, initial_value=0)
        self.play = gui.add_button("play")
        self.step = gui.add_button_group("step", ("◀ frame", "frame ▶"))
        self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1")
        self.now = gui.add_markdown("")
        self.plot = None
        self.t, self.playing, self.handles = 0, False, {}
        self.pick.on_update(lambda _: self.show(self.pick.value))
        self.slider.on_update(lambda _: self._follow_slider())
        self.play.on_click(lambda _: self.toggle())
        self.step.on_click(lambda e: self._step(1 if "▶" in e.target.value else -1))
        self.show(self.pick.value)

    # ------------------------------------------------------------------------------------------- building
    def show(self, episode_id: str) -> None:
        """Draw episode `episode_id` from scratch at its first frame."""
        with self.lock:
            ep = self.ep = self.source.load(episode_id)
            scene = self.server.scene
            scene.reset()
            scene.set_up_direction("+z")
            obj = ep.qpos[0, 27:30]  # the camera (for new pages): from the front right, the object and the maps in view
            self.server.initial_camera.look_at = obj + (-0.1, 0.2, 0.12)
            self.server.initial_camera.position = obj + (0.35, -0.6, 0.45)
            model = scene_model(ep.object)
            add_table(self.server, model)
            self.bodies = SceneBodies(self.server, model, "/robot", robot=ep.robot)
            self.ghost = SceneBodies(self.server, model, "/ghost", opacity=0.3) if ep.ghost is not None else None
            h = {}
            for name, (pts, rgb) in ep.points.items():
                h[f"/points/{name}"] = scene.add_point_cloud(f"/points/{name}", pts[0], rgb, point_size=0.012,
                                                             point_shape="circle")
            for name, (seg, rgb) in ep.lines.items():
                h[f"/lines/{name}"] = scene.add_line_segments(f"/lines/{name}", seg[0], rgb, thickness=0.002)
            if ep.wrist is not None:
                h["/human/wrist"] = scene.add_frame("/human/wrist", axes_length=0.05, axes_radius=0.003)
            x0 = -0.3 - (len(ep.maps) - 2) * MAP_SIZE[0] / 2
            for k, name in enumerate(ep.maps):  # upright on the far side of the table, facing the camera
                pos = obj + (x0 + k * (MAP_SIZE[0] + 0.04), 0.45, 0.25)
                h[f"/maps/{name}"] = scene.add_image(f"/maps/{name}", self._map(ep.maps[name][0]), *MAP_SIZE,
                                                     position=pos, wxyz=(np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0))
                scene.add_label(f"/maps/{name}/label", f"{name} map", position=(0, MAP_SIZE[1] / 2 + 0.02, 0))
            self.handles = h
            if self.plot is not None:
                self.plot.remove()
            self.plot = self._timeline(ep)
            self.slider.max = max(ep.frames - 1, 1)
            self.info.content = f"**{self.source.kind}** `{self.source.path.name}` · {episode_id} · " \
                                f"{ep.frames} frames at {ep.fps:g} Hz\n\n{ep.notes}"
            self.t = -1
            self.set_frame(0)

    def _timeline(self, ep: Episode):
        """The timeline as one picture (a live uPlot chart froze software-rendered Chromium for minutes)."""
        if not ep.timeline:
            return None
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib import pyplot as plt

        fig, ax = plt.subplots(figsize=(4.6, 2.9), dpi=90)
        t = np.arange(ep.frames) / ep.fps
        for k, (name, values) in enumerate(ep.timeline.items()):
            ax.plot(t, values, color=COLORS[k % len(COLORS)], lw=1.2, ls="--" if "geometric" in name else "-", label=name)
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=5, ncol=2, loc="upper right", framealpha=0.6)
        ax.set_title(ep.notes.replace("**", "")[:100], fontsize=7)
        fig.tight_layout()
        fig.canvas.draw()
        rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        plt.close(fig)
        return self.server.gui.add_image(rgb, label="timeline", format="png")

    @staticmethod
    def _map(m: np.ndarray) -> np.ndarray:
        return map_image(torch.as_tensor(np.asarray(m, dtype=np.float32)).reshape(-1))

    # ------------------------------------------------------------------------------------------- playback
    def set_frame(self, t: int) -> None:
        """Show frame t (clamped) of the current episode: bodies, points, lines, maps, labels, the slider."""
        with self.lock:
            ep = self.ep
            t = int(np.clip(t, 0, ep.frames - 1))
            if t == self.t:
                return
            self.t = t
            with self.server.atomic():
                self.bodies.pose(ep.qpos[t])
                if self.ghost is not None:
                    self.ghost.pose(ep.ghost[t])
                for name, (pts, _) in ep.points.items():
                    self.handles[f"/points/{name}"].points = pts[t]
                for name, (seg, _) in ep.lines.items():
                    self.handles[f"/lines/{name}"].points = seg[t]
                if ep.wrist is not None:
                    self.handles["/human/wrist"].position, self.handles["/human/wrist"].wxyz = ep.wrist[t, :3], ep.wrist[t, 3:]
                for name, maps in ep.maps.items():
                    self.handles[f"/maps/{name}"].image = self._map(maps[t])
                self.now.content = f"**frame {t}** · t = {t / ep.fps:.2f} s\n\n" + "\n\n".join(
                    f"{k}: `{v[t]}`" for k, v in ep.labels.items())
                if int(self.slider.value) != t:
                    self.slider.value = t

    def _follow_slider(self) -> None:
        """The slider moved: show its value, read under the lock. viser runs callbacks on a thread pool, so an
        earlier move's callback can run after a later one's; with the value read before the lock it pulled the
        slider back to the earlier frame (the likely cause of a browser test that waited for frame 3 in vain)."""
        with self.lock:
            self.set_frame(int(self.slider.value))

    def _step(self, delta: int) -> None:
        with self.lock:  # two quick clicks: two frames, not the same frame twice
            self.set_frame(self.t + delta)

    def toggle(self) -> None:
        self.playing = not self.playing
        self.play.label = "pause" if self.playing else "play"

    def run(self, seconds: float | None = None) -> None:
        """Serve (and play when asked) until interrupted, or for `seconds`."""
        start = clock = time.monotonic()
        origin = last = self.t
        while seconds is None or time.monotonic() - start < seconds:
            time.sleep(1.0 / REDRAW_HZ)
            now = time.monotonic()
            if not self.playing or self.t != last:  # paused, or the user moved the slider / the episode
                clock, origin = now, self.t
            if self.playing:
                target = origin + int((now - clock) * self.ep.fps * float(self.speed.value))
                if target >= self.ep.frames:  # loop
                    clock, origin, target = now, 0, 0
                self.set_frame(target)
            last = self.t

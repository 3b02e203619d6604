"""Intel RealSense depth frames (`pyrealsense2`, the `robot` extra), live or played back from a `.bag` recording.

`RealSenseSource(serial | bag, width, height, fps, real_time)` starts a pipeline with a z16 depth stream; `latest()` returns
the newest `DepthFrame` (non-blocking `poll_for_frames`; the previous frame until a new one arrives, so the loop's
age check sees a stalled camera) with the stream's intrinsics and the sensor's depth scale. Time stamps: a frame
stamped in the host-synchronised domains (`global_time`, `system_time`, ms since the epoch) is put on the loop
clock as `clock() - (wall() - stamp)`; other domains (a bag's, the hardware clock) by arrival time. A recording
plays in real time (frames a slow reader misses are dropped, as a camera's would be) unless `real_time=False`
(every frame, at the reader's pace: tests).
`pyrealsense2` is imported only here, on construction (a missing package: one line, exit 2). Depth streams
with lens distortion are refused: dextag deprojects with a plain pinhole (RealSense D4xx depth has none).

`record_depth_frames(path, frames)` writes `DepthFrame`s as a RealSense recording through a `software_device`
and `rs.recorder` (librealsense 2.57+ records ROS 2 `.db3`; it plays both `.db3` and the older `.bag`): a
rendered sequence then plays back through the same pyrealsense2 pipeline as a camera's recording.
"""

from __future__ import annotations

import importlib
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from dextag.errors import DextagError
from dextag.sensors.depth import DepthFrame, Intrinsics


def import_pyrealsense2() -> Any:
    try:
        return importlib.import_module("pyrealsense2")
    except ImportError as err:
        raise DextagError(f"realsense:pyrealsense2: expected the 'pyrealsense2' package (pip install "
                          f"'dextag[robot]'), found it missing ({err})") from None


class RealSenseSource:
    def __init__(self, serial: str | None = None, bag: Path | None = None, width: int = 640, height: int = 480,
                 fps: int = 30, rs: Any = None, clock: Callable[[], float] = time.monotonic,
                 wall: Callable[[], float] = time.time, real_time: bool = True):
        self.rs = rs or import_pyrealsense2()
        self.clock, self.wall = clock, wall
        self.pipeline = self.rs.pipeline()
        config = self.rs.config()
        if bag is not None:
            if not Path(bag).is_file():
                raise DextagError(f"{bag}: expected a RealSense .bag recording, found no file")
            config.enable_device_from_file(str(bag), repeat_playback=False)
        else:
            if serial:
                config.enable_device(serial)
            config.enable_stream(self.rs.stream.depth, width, height, self.rs.format.z16, fps)
        try:
            profile = self.pipeline.start(config)
        except RuntimeError as err:
            raise DextagError(f"realsense:{bag or serial or 'camera'}: expected a depth stream, found "
                              f"{str(err)[:80]}") from None
        if bag is not None and not real_time:  # a recording waits for its reader instead of dropping frames
            profile.get_device().as_playback().set_real_time(False)
        self.depth_scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
        k = profile.get_stream(self.rs.stream.depth).as_video_stream_profile().get_intrinsics()
        if any(abs(c) > 1e-6 for c in k.coeffs):
            raise DextagError(f"realsense:intrinsics: expected an undistorted depth stream, found {k.model} "
                              f"coefficients {list(k.coeffs)}")
        self.intrinsics = Intrinsics(int(k.width), int(k.height), float(k.fx), float(k.fy), float(k.ppx),
                                     float(k.ppy))
        self.last: DepthFrame | None = None

    def _stamp(self, frame) -> float:
        domain = frame.get_frame_timestamp_domain()
        if domain in (self.rs.timestamp_domain.global_time, self.rs.timestamp_domain.system_time):
            return self.clock() - max(0.0, self.wall() - 1e-3 * frame.get_timestamp())
        return self.clock()

    def latest(self) -> DepthFrame | None:
        frames = self.pipeline.poll_for_frames()
        if frames:
            depth = frames.get_depth_frame()
            if depth:
                self.last = DepthFrame(np.asanyarray(depth.get_data()).copy(), self.depth_scale, self.intrinsics,
                                       self._stamp(depth))
        return self.last

    def close(self) -> None:
        self.pipeline.stop()


def record_depth_frames(path: Path, frames: list[DepthFrame], fps: int = 30, rs: Any = None) -> Path:
    """Write same-sized depth frames as a RealSense recording (`.db3`), frame k stamped k/fps s (in real time)."""
    rs = rs or import_pyrealsense2()
    k = frames[0].intrinsics
    device = rs.software_device()
    sensor = device.add_sensor("Depth")
    intr = rs.intrinsics()
    intr.width, intr.height, intr.fx, intr.fy, intr.ppx, intr.ppy = k.width, k.height, k.fx, k.fy, k.ppx, k.ppy
    intr.model, intr.coeffs = rs.distortion.none, [0.0] * 5
    stream = rs.video_stream()
    stream.type, stream.index, stream.uid, stream.width, stream.height = rs.stream.depth, 0, 0, k.width, k.height
    stream.fps, stream.bpp, stream.fmt, stream.intrinsics = fps, 2, rs.format.z16, intr
    profile = sensor.add_video_stream(stream)
    sensor.add_read_only_option(rs.option.depth_units, float(frames[0].depth_scale))
    recorder = rs.recorder(str(path), device)
    queue = rs.frame_queue(len(frames) + 1)
    sensor.open(profile)
    sensor.start(queue)
    for n, frame in enumerate(frames):
        sw = rs.software_video_frame()
        sw.pixels, sw.bpp, sw.stride = np.ascontiguousarray(frame.depth, np.uint16), 2, 2 * k.width
        sw.timestamp, sw.domain, sw.frame_number = 1e3 * n / fps, rs.timestamp_domain.hardware_clock, n
        sw.profile = profile.as_video_stream_profile()
        sensor.on_video_frame(sw)
        time.sleep(1.0 / fps)  # the recorder drops frames fed faster than the stream's rate
    sensor.stop()
    sensor.close()
    del recorder  # the recording is written when the recorder goes
    return Path(path)

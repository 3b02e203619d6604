"""The `Demo` record: one demonstration, time-aligned at a common rate `fps`.

Frames: `wrist_*`, `object_*` in the world frame (z-up, table top z = 0); `fingertip_*` in the wrist
frame (the robot palm frame `right_palm_link`: +x palmar normal, +y thumb side, +z distal), thumb ->
little. Quaternions wxyz. Units SI (m, s); tactile maps in the glove's units (`GloveLayout.units`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SCHEMA_VERSION = 1
PHASES = ("unknown", "approach", "pickup", "reorient", "functional", "place")  # phase (T,) int8 indexes this
FINGER_NAMES = ("thumb", "index", "middle", "ring", "little")
UNITS = {"t": "s", "pos": "m", "quat": "wxyz", "tactile": "N", "qpos": "rad"}

# field -> (shape with "T" for the time axis, dtype, required). The one table the store and validator use.
FIELDS: dict[str, tuple[tuple, str, bool]] = {
    "t": (("T",), "float64", True),
    "wrist_pos": (("T", 3), "float64", True),
    "wrist_quat": (("T", 4), "float64", True),
    "fingertip_pos": (("T", 5, 3), "float64", True),
    "fingertip_quat": (("T", 5, 4), "float64", True),
    "tactile_raw": (("T", 24, 32), "float32", False),
    "tactile": (("T", 24, 32), "float32", False),
    "object_pos": (("T", 3), "float64", True),
    "object_quat": (("T", 4), "float64", True),
    "hand_qpos": (("T", 20), "float64", False),
    "arm_qpos": (("T", 7), "float64", False),
    "phase": (("T",), "int8", True),
}
ATTRS = ("object", "source", "fps")
QUAT_FIELDS = ("wrist_quat", "fingertip_quat", "object_quat")


@dataclass
class Demo:
    """One demonstration. Arrays have the time axis first (T frames at `fps`)."""

    demo_id: str
    object: str  # a name in the dataset's object catalogue
    fps: float  # Hz; t[k] = t[0] + k / fps
    t: np.ndarray  # (T,) s
    wrist_pos: np.ndarray  # (T,3) m, world
    wrist_quat: np.ndarray  # (T,4) wxyz, world
    fingertip_pos: np.ndarray  # (T,5,3) m, wrist frame, thumb -> little
    fingertip_quat: np.ndarray  # (T,5,4) wxyz, wrist frame
    tactile_raw: np.ndarray | None  # (T,24,32) float32 raw glove maps (NaN allowed only at missing cells)
    tactile: np.ndarray | None  # (T,24,32) float32 background-corrected, max(raw - bg, 0); 0 at missing cells
    object_pos: np.ndarray  # (T,3) m, world
    object_quat: np.ndarray  # (T,4) wxyz, world
    hand_qpos: np.ndarray | None = None  # (T,20) rad, after retargeting (MJCF joint order)
    arm_qpos: np.ndarray | None = None  # (T,7) rad, after retargeting
    phase: np.ndarray | None = None  # (T,) int8 index into PHASES; None -> all "unknown"
    source: str = "unknown"  # e.g. "wuji_glove", "synthetic", "oakink2"
    extras: dict[str, np.ndarray] = field(default_factory=dict)  # e.g. true_contact (T,5)

    @property
    def num_frames(self) -> int:
        return int(len(self.t))

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    @property
    def is_reference(self) -> bool:
        """True once retargeting filled both robot joint trajectories."""
        return self.hand_qpos is not None and self.arm_qpos is not None

    def arrays(self) -> dict[str, np.ndarray]:
        """The present array fields (`FIELDS` order); a missing phase is given as all-"unknown"."""
        out = {name: getattr(self, name) for name in FIELDS if getattr(self, name) is not None}
        if self.phase is None:
            out["phase"] = np.zeros(len(self.t), np.int8)
        return out

    def slice(self, start: int, stop: int, demo_id: str | None = None) -> Demo:
        """Frames [start, stop) as a new Demo (extras with a leading T axis are sliced too)."""
        T = self.num_frames
        kw = {name: (None if getattr(self, name) is None else getattr(self, name)[start:stop]) for name in FIELDS}
        extras = {k: (v[start:stop] if v.ndim and v.shape[0] == T else v) for k, v in self.extras.items()}
        return Demo(demo_id=demo_id or self.demo_id, object=self.object, fps=self.fps, source=self.source,
                    extras=extras, **kw)

"""Deploy-time feedback on a writing target's pen tip (opt-in; not in the paper).

A student follows the target object path within the paper's limits, which let a held pen turn by tens of
degrees: its tip then writes the letters a few centimetres off, the same offset for a whole word. `TipFeedback`
integrates the tip's error on the target's functional (writing) frames into an offset of the commanded object
path, so the student is asked to carry the pen where its tip lands on the letters:

    integral += gain * dt * e(k),  e(k) = tip_target(k) - tip(k)     on functional frames,
    integral -= gain * dt * integral                                 elsewhere (back to the plain target),
    offset = integral + proportional * e(k)  (functional frames; else the integral),

with |integral| and |offset| clamped to `max_offset`. It needs the object's pose, which a real cell has from its pose
estimator and the sim from its state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dextag.constants import CONTROL_DT
from dextag.paths.segments import point_world


@dataclass(frozen=True)
class TipFeedbackConfig:
    gain: float = 0.0  # 1/s, integral gain (0: off); 1/gain is the time constant of the correction
    proportional: float = 0.0  # offset per metre of tip error, on top of the integral
    max_offset: float = 0.05  # m, the largest shift of the commanded path


class TipFeedback:
    def __init__(self, cfg: TipFeedbackConfig, target_pos: np.ndarray, target_quat: np.ndarray, active: np.ndarray,
                 tip_local: np.ndarray, dt: float = CONTROL_DT):
        self.cfg, self.dt, self.tip_local, self.active = cfg, dt, np.asarray(tip_local, np.float64), active
        self.target_tip = point_world(np.asarray(target_pos, np.float64), np.asarray(target_quat, np.float64),
                                      self.tip_local)
        self.integral, self.offset = np.zeros(3), np.zeros(3)

    def update(self, frame: int, object_pos: np.ndarray, object_quat: np.ndarray) -> np.ndarray:
        """The offset (3,) m for the commanded path after the object reached `object_pos`/`object_quat` (wxyz) at
        target frame `frame`."""
        k = min(frame, len(self.active) - 1)
        step = self.cfg.gain * self.dt
        if self.active[k]:
            tip = point_world(np.asarray(object_pos, np.float64), np.asarray(object_quat, np.float64), self.tip_local)
            error = self.target_tip[k] - tip
            self.integral = _clamp(self.integral + step * error, self.cfg.max_offset)
            self.offset = _clamp(self.integral + self.cfg.proportional * error, self.cfg.max_offset)
        else:
            self.integral = self.integral * (1.0 - step)
            self.offset = self.integral
        return self.offset


def _clamp(v: np.ndarray, limit: float) -> np.ndarray:
    norm = float(np.linalg.norm(v))
    return v * (limit / norm) if norm > limit else v

"""`SynthConfig`: the synthetic generator's settings (`synth.generate`, `dextag data synth`): device rates, the
demonstrator pool, the glove, and the physics-in-the-loop rules a plan must pass (`synth.truth`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from dextag.constants import DEMO_FPS
from dextag.synth.glove import GloveConfig
from dextag.synth.replay import ReplayConfig


@dataclass(frozen=True)
class SynthConfig:
    """Rates (Hz) of the simulated devices, the demonstrator pool, the glove."""

    fps: float = DEMO_FPS  # truth is scripted at this rate
    fingertip_rate: float = 60.0  # EMF modules (glove device clock)
    tracker_rate: float = 72.0  # Quest controller
    camera_rate: float = 30.0  # object pose estimator
    demonstrators: int = 3  # hands in the pool; each demo uses one
    glove: GloveConfig = field(default_factory=GloveConfig)
    controller_to_wrist_pos: tuple[float, float, float] = (0.06, 0.0, 0.02)  # = ImportConfig default
    calibration_seconds: float = 1.0  # per calibration pose
    fmt: str = "jsonl"
    physics: bool = True  # record the plan as simulated in MuJoCo (False: the kinematic plan itself)
    max_attempts: int = 12  # plans drawn per demo until one holds in physics. Hammer plans hold 6-13 % of the time
    # (seed 0: 6.3 %, 64 of 140 demos kept failed even with 12); a rejected plan stops simulating once it cannot pass
    max_off_plan_share: float = 0.2  # of frames the simulated object may be outside the limits of the planned pose
    max_penetration: float = 0.003  # m, clean-demo rule on the recorded truth
    min_lift: float = 0.02  # m: the simulated object must clear the table by this much (every plan picks it up)
    require_replay: bool = True  # the recorded demo must also pass the consistency replay (`replay.replay`)
    sim: ReplayConfig = field(default_factory=ReplayConfig)  # the physics (same as the consistency replay)
    write_letters: int = 0  # > 0: pen demos write a word of this many random capitals (`dextag traj`'s font);
    # 0: 2-4 random strokes
    same_plan: tuple[int, int] | None = None  # (demo index, attempt): every demo replays that one plan and writes
    # its own word (drawn from [seed, k, WORD_STREAM]); one attempt each, kept whatever the physics does

"""The paper's constants, in one place. Stage configs take their defaults from here.

Source: DexTaG paper (shared/reference/dextag-paper.tex), sections on the tactile rewards, the retargeter
observations and the experimental setup. SI units.
"""

from __future__ import annotations

# --- glove / tactile map -------------------------------------------------------------------------
TACTILE_ROWS = 24
TACTILE_COLS = 32
TACTILE_PIXELS = TACTILE_ROWS * TACTILE_COLS  # P = 768, flattened row-major
N_FINGERS = 5  # thumb -> little

# --- simulated tactile sensor ----------------------------------------------------------------------
TACTILE_STIFFNESS = 2000.0  # N/m, normal force = stiffness * penetration depth
TACTILE_N_POINTS = 700  # approximately, on the palm-facing surfaces

# --- tactile rewards --------------------------------------------------------------------------------
K_PROX = 50.0  # r_prox = sum_i g_i exp(-K_PROX * max(d_i, 0)), d in metres
K_TAC = 4.0  # r_tac = exp(-K_TAC * E_tac)
BLUR_SIGMA = 1.0  # 3x3 Gaussian on the normalised maps
BLUR_SIZE = 3
NORM_FLOOR = 1.0  # N(x) = sqrt(clip(x / max(NORM_FLOOR, max x), 0, 1))
NORM_GAMMA = 0.5
GEOM_GATE_DISTANCE = 0.02  # m, ManipTrans-style geometric contact label (Geom-gated variant)

# --- retargeter observations ------------------------------------------------------------------------
FUTURE_WINDOW = 32  # K future reference frames ...
FUTURE_STRIDE = 2  # ... subsampled at stride 2 -> 16 frames for the TCN
FUTURE_FRAMES = FUTURE_WINDOW // FUTURE_STRIDE
CRITIC_HISTORY = 8  # past steps of proprioception-action history (critic only)
N_ARM_JOINTS = 7
N_HAND_JOINTS = 20
N_ACTIONS = N_ARM_JOINTS + N_HAND_JOINTS  # 27-D joint-position targets

# --- terminations (retargeter) -----------------------------------------------------------------------
FINGERTIP_ERROR_LIMITS = (0.057, 0.064, 0.071, 0.086, 0.086)  # m, thumb -> little
OBJECT_POS_LIMIT = 0.058  # m
OBJECT_ROT_LIMIT_DEG = 43.7  # degrees; rotation about a symmetric object's axis is ignored
TABLE_FORCE_SCHEDULE = ((0, 500.0), (10_000, 100.0), (20_000, 50.0))  # (training step, N), linear, then flat
MAX_LINEAR_SPEED = 100.0  # m/s, wrist / object
MAX_ANGULAR_SPEED = 200.0  # rad/s, wrist / object, and mean |hand joint velocity|
# a pickup (the real-world protocol's first stage, and the eval metric): the object lifted this far above its start
LIFT_HEIGHT = 0.03  # m

# --- simulation timing (env default, measured sweet spot) -------------------------------------------
SIM_DT = 0.005  # s
CONTROL_SUBSTEPS = 4  # -> 50 Hz control
CONTROL_DT = SIM_DT * CONTROL_SUBSTEPS
DEMO_FPS = 50.0  # demos are resampled to the control rate by default

# --- model ----------------------------------------------------------------------------------------
PAPER_PARAM_COUNT = 1.9e6  # the paper's retargeter size

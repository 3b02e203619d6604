"""Path geometry shared by the demonstration sources: pose segments sampled at a fixed rate (`paths.segments`),
a single-stroke font (`paths.font`) and the pen-writing strokes and their timing (`paths.writing`).

Below `traj` (rule-based object trajectories, `dextag traj`) and `synth` (synthetic demos write the same letters),
which both use them, and `deploy` (the writing metrics).
"""

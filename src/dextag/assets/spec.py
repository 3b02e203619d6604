"""The one way dextag starts an `MjSpec`: radians everywhere, limits inferred from ranges."""

from __future__ import annotations

import mujoco


def new_spec(model_name: str) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = model_name
    spec.compiler.autolimits = True
    spec.compiler.degree = False  # every angle here is in radians
    return spec

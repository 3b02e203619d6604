"""A tiny reference file recorded from the real pen scene (no synthetic-data pipeline needed).

The arm and hand follow a smooth command from the home pose; the recorded states are the reference
(so open-loop replay tracks it). Phases: first half approach/pickup, second half reorient.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from dextag.constants import CONTROL_DT


def write_recorded_refs(path, n_refs: int = 2, length: int = 30) -> list[str]:
    from dextag.assets.objects import get_object
    from dextag.assets.scene import build_scene
    from dextag.data.demo import PHASES, Demo
    from dextag.data.store import write_dataset
    from dextag.geometry import inverse_transform_points
    from dextag.sim.backend import make_backend
    from dextag.sim.model import prepare_model

    obj = get_object("pen")
    sim = prepare_model(build_scene(obj))
    demos = []
    for r in range(n_refs):
        be = make_backend("cpu", sim, 1, 4, object_parts=obj.parts, nthread=1)
        s = be.state()
        q0 = s.qpos[:, :27].clone()
        rows = {k: [] for k in ("q", "wp", "wq", "tips", "op", "oq")}
        for k in range(length):
            q = q0.clone()
            q[:, 7:] += (0.2 + 0.1 * r) * math.sin(math.pi * k / length)
            q[:, 1] += 0.03 * k / length
            if k:
                be.step(q)
                s = be.state()
            rows["q"].append(q[0].double().numpy())
            rows["wp"].append(s.wrist_pos[0].double().numpy())
            rows["wq"].append(s.wrist_quat[0].double().numpy())
            rows["tips"].append(inverse_transform_points(s.wrist_pos, s.wrist_quat, s.fingertip_pos)[0].double().numpy())
            rows["op"].append(s.object_pos[0].double().numpy())
            rows["oq"].append(s.object_quat[0].double().numpy())
        st = {k: np.stack(v) for k, v in rows.items()}
        phase = np.full(length, PHASES.index("reorient"), dtype=np.int8)
        phase[: length // 2] = PHASES.index("approach")
        phase[length // 4: length // 2] = PHASES.index("pickup")
        tactile = np.zeros((length, 24, 32), np.float32)
        demos.append(Demo(
            demo_id=f"rec{r}", object="pen", fps=1.0 / CONTROL_DT, t=np.arange(length) * CONTROL_DT,
            wrist_pos=st["wp"], wrist_quat=st["wq"], fingertip_pos=st["tips"],
            fingertip_quat=np.tile(np.array([1.0, 0, 0, 0]), (length, 5, 1)), tactile_raw=None, tactile=tactile,
            object_pos=st["op"], object_quat=st["oq"], hand_qpos=st["q"][:, 7:], arm_qpos=st["q"][:, :7],
            phase=phase, source="recorded-sim"))
    write_dataset(path, demos)
    return [d.demo_id for d in demos]

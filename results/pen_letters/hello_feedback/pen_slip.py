"""How far a student's pen moves in its grasp while it writes: one sim attempt of `dextag deploy` (feedback as
given), recording the pen's pose in the palm frame every step. python pen_slip.py POLICY TARGET REFS NOSLIP
Prints the pen's palm-frame position and rotation each second and the drift from t = 6 s (after the reorientation)."""
import json
import sys
from pathlib import Path

import numpy as np
import torch

from dextag.deploy import run as RUN
from dextag.deploy import sim_robot as SR
from dextag.deploy.onnx_io import OnnxPolicy
from dextag.deploy.sim_robot import SimRobotConfig
from dextag.deploy.start import demo_relative_start
from dextag.deploy.tip_feedback import TipFeedbackConfig
from dextag.geometry import quat_angle, quat_apply, quat_conj, quat_mul

torch.set_num_threads(1)
policy, target, refs, noslip = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]), int(sys.argv[4])
rec = []
pose = SR.SimRobot.object_pose


def recording_pose(self):
    p, q = pose(self)
    palm = self.model.body("right_palm_link").id
    inv = quat_conj(torch.as_tensor(self.data.xquat[palm].copy()))
    rec.append((self.data.time, quat_apply(inv, torch.as_tensor(p - self.data.xpos[palm])).numpy(),
                quat_mul(inv, torch.as_tensor(q)).numpy()))
    return p, q


SR.SimRobot.object_pose = recording_pose
tg = RUN.load_target(target)
start, _ = demo_relative_start(RUN.sim_scene(tg.object), tg.pos[0], tg.quat[0], refs)
cfg = RUN.SimSessionConfig(attempts=1, start_qpos=start, tip_feedback=TipFeedbackConfig(3.0, 1.0),
                           robot=SimRobotConfig(noslip_iterations=noslip))
(res,), _ = RUN.run_sim(OnnxPolicy(policy), tg, cfg)
t = np.array([r[0] for r in rec])
i6 = int(np.argmin(abs(t - 6.0)))
out = {"noslip": noslip, "tracked": round(res.tracked, 3), "per_second": []}
for s in np.arange(6.0, t[-1], 1.0):
    i = int(np.argmin(abs(t - s)))
    out["per_second"].append({"t": round(float(t[i]), 1),
                              "moved_mm": round(1000 * float(np.linalg.norm(rec[i][1] - rec[i6][1])), 1),
                              "turned_deg": round(float(np.degrees(quat_angle(torch.as_tensor(rec[i][2]),
                                                                              torch.as_tensor(rec[i6][2])))), 1)})
print(json.dumps(out, indent=1))

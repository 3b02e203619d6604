"""One sim attempt of a student on a pen-writing trajectory: the written tip path against the planned one.

    python tip_path.py STUDENT.onnx TRAJ.h5 START_REFS.h5 OUT.png

Prints JSON: pen-down frames, the share of them with the tip within 5 mm of the table, the tip's mean / 95th
percentile xy error on them, and the share of the trajectory tracked within the limits.
"""

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from dextag.assets.objects import get_object  # noqa: E402
from dextag.data.store import open_dataset  # noqa: E402
from dextag.deploy.onnx_io import OnnxPolicy  # noqa: E402
from dextag.deploy.run import SimSessionConfig, load_target, run_sim, sim_scene  # noqa: E402
from dextag.deploy.start import demo_relative_start  # noqa: E402
from dextag.traj.io import pen_geometry  # noqa: E402
from dextag.traj.path import rotate_np  # noqa: E402

torch.set_num_threads(1)
policy_path, traj_path, refs_path, out = sys.argv[1:5]
target = load_target(traj_path, None)
start, _ = demo_relative_start(sim_scene(target.object), target.pos[0], target.quat[0], refs_path)
(attempt,), _ = run_sim(OnnxPolicy(policy_path), target, SimSessionConfig(attempts=1, start_qpos=start))
geom = pen_geometry(get_object(target.object))
tip_obj = np.asarray(geom.pen_axis) * geom.tip_offset
n = min(len(attempt.object_pos), len(target.pos))
planned = target.pos[:n] + rotate_np(target.quat[:n], np.broadcast_to(tip_obj, (n, 3)))
written = attempt.object_pos[:n] + rotate_np(attempt.object_quat[:n], np.broadcast_to(tip_obj, (n, 3)))
down = np.asarray(next(iter(open_dataset(traj_path))).extras["pen_down"][:n]).astype(bool)
err = np.linalg.norm(written[down, :2] - planned[down, :2], axis=1)
summary = {"pen_down_frames": int(down.sum()), "tip_on_table_share": round(float((written[down, 2] < 0.005).mean()), 3),
           "tip_xy_error_mean_mm": round(1000 * float(err.mean()), 1),
           "tip_xy_error_p95_mm": round(1000 * float(np.percentile(err, 95)), 1),
           "tracked": round(float(attempt.tracked), 4), "stage": attempt.stage}
print(json.dumps(summary))

fig, (ax, az) = plt.subplots(1, 2, figsize=(12, 4.5))
segments = np.split(np.arange(n), np.flatnonzero(np.diff(down.astype(int))) + 1)
for k, seg in enumerate(s for s in segments if down[s[0]]):
    ax.plot(planned[seg, 0], planned[seg, 1], "-", color="tab:blue", lw=2, label="planned (pen down)" if k == 0 else None)
    on = seg[written[seg, 2] < 0.005]
    ax.plot(written[seg, 0], written[seg, 1], "-", color="tab:red", lw=1, label="written tip, same frames" if k == 0 else None)
    ax.plot(written[on, 0], written[on, 1], ".", color="k", ms=2, label="tip within 5 mm of the table" if k == 0 else None)
ax.set_aspect("equal")
ax.set_xlabel("x (m, world)")
ax.set_ylabel("y (m, world)")
ax.legend(fontsize=8)
ax.set_title("tip path: planned vs written")
t = np.arange(n) / 50.0
az.plot(t, planned[:, 2] * 1000, label="planned tip height")
az.plot(t, written[:, 2] * 1000, label="written tip height")
az.set_ylim(-10, 1000 * planned[:, 2].max() + 20)  # a pen knocked off the table falls out of the picture
az.set_xlabel("t (s)")
az.set_ylabel("tip z (mm)")
az.legend(fontsize=8)
fig.suptitle(f"{target.demo_id}: stage {attempt.stage}, {100 * attempt.tracked:.1f} % tracked within the limits")
fig.tight_layout()
fig.savefig(out, dpi=110)

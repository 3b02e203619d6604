"""ONNX export with a manifest and golden I/O, and the onnxruntime policy the deploy loop runs.

Files written by `export_*` (atomically): `NAME.onnx`, `NAME.json` (manifest), `NAME.golden.npz`
(golden inputs `in/<name>` and outputs `out/actions` computed by torch at export time).

Manifest (`MANIFEST_SCHEMA_VERSION` = 1):
- `schema_version`, `kind` ("student" | "teacher"), `source` (the run), `opset`;
- `inputs`: ordered list of {`name`, `shape` (−1 = batch), `dtype` "float32", `terms`: [{name, start,
  stop}] column slices of the last axis (from `envs.obs.obs_spec`)};
- `outputs`: [{`name` "actions", `shape` [−1, 27]}];
- `joint_names` (27: xArm7 joint1..7, WUJI hand 20, MJCF order) and `action_space`:
  {`type` "normalised_joint_targets", `ctrl_low`, `ctrl_high`} (rad; target = low + (a+1)/2·(high−low)),
  or for a teacher trained in residual mode `type` "residual_joint_targets" + `residual_scale` (27 values, rad per unit action: arm, then hand)
  (target = reference joints of the next frame + scale·a);
- `control_rate_hz`, `future_offsets` (frames ahead of the current one), `points_frame`, `camera`
  (the wrist-camera config the student was trained with); observation normalisation is inside the model.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn

from dextag.assets.scene import compile_scene
from dextag.constants import CONTROL_DT, N_ACTIONS
from dextag.deploy.obs import FUTURE_OFFSETS
from dextag.deploy.robot import JOINT_NAMES
from dextag.envs.obs import group_shape, obs_spec
from dextag.envs.config import residual_scales
from dextag.errors import DextagError
from dextag.rl.config import load_config, rsl_rl_cfg
from dextag.rl.models import TactileTCNActor
from dextag.rl.run_dir import load_checkpoint
from dextag.utils.atomic import atomic_path, write_text_atomic

MANIFEST_SCHEMA_VERSION = 1
OPSET = 18


def _terms(group: str, variant: str = "full") -> list[dict]:
    out, start = [], 0
    for name, shape in obs_spec(variant)[group]:
        width = int(np.prod(shape[-1:] if len(shape) > 1 else shape))
        out.append({"name": name, "start": start, "stop": start + width})
        start += width
    return out


def default_ctrl_range() -> tuple[np.ndarray, np.ndarray]:
    """The scene actuators' ctrlrange (arm 7, hand 20), rad — the env's action mapping."""
    rng = compile_scene("pen").actuator_ctrlrange[:N_ACTIONS]
    return rng[:, 0].copy(), rng[:, 1].copy()


def _export(module: nn.Module, inputs: dict[str, torch.Tensor], path: Path, manifest: dict, seed: int = 0) -> Path:
    module = module.eval()
    path = Path(path)
    names = list(inputs)
    dynamic = {n: {0: "batch"} for n in names} | {"actions": {0: "batch"}}
    with atomic_path(path, suffix=".onnx") as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # the TorchScript exporter: dynamic axes, opset 18
        torch.onnx.export(module, tuple(inputs.values()), str(tmp), input_names=names, output_names=["actions"],
                          opset_version=OPSET, dynamic_axes=dynamic, dynamo=False)
    g = torch.Generator().manual_seed(seed)
    golden_in = {n: torch.randn((4, *t.shape[1:]), generator=g) for n, t in inputs.items()}
    with torch.no_grad():
        golden_out = module(*golden_in.values()).numpy()
    with atomic_path(path.with_suffix(".golden.npz"), suffix=".npz") as tmp:
        np.savez(tmp, **{f"in/{n}": v.numpy() for n, v in golden_in.items()}, **{"out/actions": golden_out})
    manifest = dict(manifest)
    terms = manifest.pop("terms")
    manifest = {"schema_version": MANIFEST_SCHEMA_VERSION, "opset": OPSET,
                "inputs": [{"name": n, "shape": [-1, *inputs[n].shape[1:]], "dtype": "float32",
                            "terms": terms.get(n, [])} for n in names],
                "outputs": [{"name": "actions", "shape": [-1, N_ACTIONS]}],
                "joint_names": list(JOINT_NAMES), "control_rate_hz": 1.0 / CONTROL_DT, **manifest}
    write_text_atomic(path.with_suffix(".json"), json.dumps(manifest, indent=2) + "\n")
    return path


def export_student(student, path: Path, n_points: int, source: str = "", camera=None,
                   ctrl_range: tuple[np.ndarray, np.ndarray] | None = None) -> Path:
    low, high = default_ctrl_range() if ctrl_range is None else ctrl_range
    inputs = {"student": torch.zeros(1, student.proprio_dim),
              "student_future": torch.zeros(1, *student.future_shape),
              "student_points": torch.zeros(1, n_points, 3)}
    manifest = {"kind": "student", "source": str(source),
                "terms": {"student": _terms("student"), "student_future": _terms("student_future")},
                "action_space": {"type": "normalised_joint_targets", "ctrl_low": list(map(float, low)),
                                 "ctrl_high": list(map(float, high))},
                "future_offsets": FUTURE_OFFSETS.tolist(),
                "points_frame": "world frame minus the current wrist (palm) position, m",
                "camera": asdict(camera) if camera is not None else None}
    return _export(student, inputs, path, manifest)


def export_teacher(run: Path, path: Path) -> Path:
    """The PPO actor of a `dextag train` run (last checkpoint) as ONNX: inputs `obs` (policy) and `future`."""
    from tensordict import TensorDict

    cfg = load_config(Path(run) / "config.json")
    spec = obs_spec(cfg.variant)
    actor_cfg = dict(rsl_rl_cfg(cfg)["actor"])
    actor_cfg.pop("class_name")
    obs = TensorDict({g: torch.zeros(1, *group_shape(spec, g)) for g in ("policy", "future")}, batch_size=[1])
    actor = TactileTCNActor(obs, {"actor": ["policy", "future"]}, "actor", N_ACTIONS, **actor_cfg)
    actor.load_state_dict(load_checkpoint(Path(run))["actor_state_dict"])
    module = actor.as_onnx()
    low, high = default_ctrl_range()
    inputs = {"obs": torch.zeros(1, *group_shape(spec, "policy")), "future": torch.zeros(1, *group_shape(spec, "future"))}
    action_space = {"type": "normalised_joint_targets", "ctrl_low": list(map(float, low)),
                    "ctrl_high": list(map(float, high))}
    if cfg.env.action_mode == "residual":  # target = reference joints(t+1) + scale * a
        action_space |= {"type": "residual_joint_targets",
                         "residual_scale": residual_scales(cfg.env).tolist()}  # (27,) rad per unit
    manifest = {"kind": "teacher", "source": str(run), "terms": {"obs": _terms("policy", cfg.variant),
                                                                 "future": _terms("future", cfg.variant)},
                "action_space": action_space,
                "future_offsets": FUTURE_OFFSETS.tolist()}
    return _export(module, inputs, path, manifest)


MANIFEST_INPUTS = {"student": ("student", "student_future", "student_points"), "teacher": ("obs", "future")}


def load_manifest(mpath: Path) -> dict:
    """The manifest `dextag export` wrote beside a model, checked field by field (an edited or foreign file is a
    one-line `DextagError` naming it and the field, never a traceback later in the control loop)."""
    from dextag.utils.json_file import read_json

    manifest = read_json(mpath, "the manifest written by `dextag export`")

    def fail(field: str, expected: str, found) -> None:
        raise DextagError(f"{mpath}:{field}: expected {expected}, found {str(found)[:60]}")

    if not isinstance(manifest, dict):
        fail("/", "a JSON object", type(manifest).__name__)
    if manifest.get("schema_version") != MANIFEST_SCHEMA_VERSION:
        fail("schema_version", str(MANIFEST_SCHEMA_VERSION), repr(manifest.get("schema_version")))
    if manifest.get("joint_names") != list(JOINT_NAMES):
        fail("joint_names", "the 27 xArm7 + WUJI joints in order", "another list")
    kind = manifest.get("kind")
    if kind not in MANIFEST_INPUTS:
        fail("kind", " or ".join(map(repr, MANIFEST_INPUTS)), repr(kind))
    inputs = manifest.get("inputs")
    if not (isinstance(inputs, list) and all(isinstance(i, dict) and isinstance(i.get("name"), str)
                                             and isinstance(i.get("shape"), list)
                                             and all(isinstance(d, int) for d in i["shape"]) for i in inputs)):
        fail("inputs", "a list of {name, shape: [ints]}", repr(inputs))
    names = tuple(i["name"] for i in inputs)
    if names != MANIFEST_INPUTS[kind]:
        fail("inputs", f"the inputs of a {kind} model {list(MANIFEST_INPUTS[kind])}", list(names))
    points = next((i["shape"] for i in inputs if i["name"] == "student_points"), None)
    if points is not None and not (len(points) == 3 and points[1] > 0 and points[2] == 3):
        fail("inputs/student_points/shape", "[-1, N > 0, 3]", points)
    space = manifest.get("action_space")
    if not (isinstance(space, dict) and all(isinstance(space.get(k), list) and len(space[k]) == N_ACTIONS
                                            and all(isinstance(v, (int, float)) for v in space[k])
                                            for k in ("ctrl_low", "ctrl_high"))):
        fail("action_space", f"ctrl_low and ctrl_high of {N_ACTIONS} numbers", repr(space))
    return manifest


class OnnxPolicy:
    """onnxruntime session + manifest. `__call__(obs {name: (1, …)}) -> (27,)` normalised actions."""

    def __init__(self, path: Path):
        import onnxruntime as ort

        self.path = Path(path)
        self.manifest = load_manifest(self.path.with_suffix(".json"))
        try:
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = 1  # batch-1 control-loop inference: one thread has the lowest latency
            self.session = ort.InferenceSession(str(self.path), opts, providers=["CPUExecutionProvider"])
        except Exception as err:
            raise DextagError(f"{self.path}: expected an ONNX model, found {type(err).__name__}") from None
        got = [i.name for i in self.session.get_inputs()]
        want = [i["name"] for i in self.manifest["inputs"]]
        if got != want:
            raise DextagError(f"{self.path}: inputs {got} do not match the manifest's {want}")
        self.input_names = want

    @property
    def ctrl_range(self) -> tuple[np.ndarray, np.ndarray]:
        a = self.manifest["action_space"]
        return np.asarray(a["ctrl_low"]), np.asarray(a["ctrl_high"])

    def run(self, inputs: dict[str, np.ndarray]) -> np.ndarray:
        missing = [n for n in self.input_names if n not in inputs]
        if missing:
            raise ValueError(f"OnnxPolicy: missing inputs {missing}")
        feed = {n: np.ascontiguousarray(inputs[n], dtype=np.float32) for n in self.input_names}
        return self.session.run(["actions"], feed)[0]

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self.run(obs)[0]

    def check_golden(self, atol: float = 1e-5) -> float:
        """Max |onnxruntime − torch| on the golden inputs; raises if above `atol`."""
        g = np.load(self.path.with_suffix(".golden.npz"))
        out = self.run({n: g[f"in/{n}"] for n in self.input_names})
        err = float(np.abs(out - g["out/actions"]).max())
        if err > atol:
            raise DextagError(f"{self.path}: golden outputs differ by {err:.2e} (limit {atol:.0e})")
        return err

"""Camera extrinsic calibration file: where a depth / RGB-D camera's optical frame sits (docs/deployment.md).

JSON object, validated on load (any problem: one `DextagError` line naming the file and the field):

    {"schema": "dextag.camera_calibration", "schema_version": 1,
     "parent": "world" | "robot_base" | "palm",
     "camera_in_parent": [[r00, r01, r02, tx], [r10, r11, r12, ty], [r20, r21, r22, tz], [0, 0, 0, 1]],
     "comment": "optional free text"}

- `camera_in_parent` maps camera-frame points to the parent frame (m): p_parent = T · p_camera. The camera frame
  is the optical frame of RealSense and FoundationPose (OpenCV: x right, y down, z forward along the view).
- `parent`: `world` is dextag's table frame (z up, table top at z = 0; an overhead camera); `robot_base` the
  xArm's `link_base` (the usual eye-to-hand result; the scene places the base in the world); `palm` the WUJI
  palm body (`right_palm_link`, an eye-in-hand / hand-eye result; a wrist camera).
- The rotation must be orthonormal with determinant +1 (within `ORTHO_TOL`), the last row (0, 0, 0, 1) and the
  translation under `MAX_TRANSLATION` m.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dextag.errors import DextagError

SCHEMA = "dextag.camera_calibration"
SCHEMA_VERSION = 1
PARENTS = ("world", "robot_base", "palm")
ORTHO_TOL = 1e-4  # |R^T R - I| max: a calibration printed with 6 digits passes, a scaled or sheared one does not
MAX_TRANSLATION = 10.0  # m: further is a unit mistake (mm for m), not a camera in the cell
MAX_FILE_BYTES = 1 << 20
KEYS = {"schema", "schema_version", "parent", "camera_in_parent", "comment"}


@dataclass(frozen=True)
class CameraCalibration:
    parent: str  # one of PARENTS
    camera_in_parent: np.ndarray  # (4,4) float64, optical camera frame -> parent frame, m
    path: str = "<memory>"

    def to_json(self) -> str:
        return json.dumps({"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "parent": self.parent,
                           "camera_in_parent": np.asarray(self.camera_in_parent).tolist()}, indent=1) + "\n"


def check_rigid(T, where: str, field: str) -> np.ndarray:
    """(4,4) float64 of a rigid transform, or a one-line `DextagError` saying what is wrong."""
    try:
        T = np.asarray(T, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise DextagError(f"{where}:{field}: expected a 4x4 matrix of numbers, found {str(T)[:40]}") from None
    if T.shape != (4, 4):
        raise DextagError(f"{where}:{field}: expected a 4x4 matrix, found shape {T.shape}")
    if not np.isfinite(T).all():
        raise DextagError(f"{where}:{field}: expected finite numbers, found NaN or inf")
    if np.abs(T[3] - [0, 0, 0, 1]).max() > ORTHO_TOL:
        raise DextagError(f"{where}:{field}: expected the last row 0 0 0 1, found {T[3].tolist()}")
    R = T[:3, :3]
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > ORTHO_TOL or np.linalg.det(R) < 0:
        raise DextagError(f"{where}:{field}: expected a rotation (orthonormal, det +1) in the top-left 3x3, found "
                          f"|R^T R - I| = {err:.2g}, det {np.linalg.det(R):.3g}")
    if np.linalg.norm(T[:3, 3]) > MAX_TRANSLATION:
        raise DextagError(f"{where}:{field}: expected a translation in metres under {MAX_TRANSLATION:g}, found "
                          f"{np.linalg.norm(T[:3, 3]):.4g} (millimetres?)")
    return T


def load_camera_calibration(path: str | Path) -> CameraCalibration:
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise DextagError(f"{path}: expected a calibration JSON under {MAX_FILE_BYTES} bytes, found {size}")
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DextagError(f"{path}: expected a camera calibration JSON file, found {type(err).__name__}: "
                          f"{str(err)[:60]}") from None
    if not isinstance(doc, dict):
        raise DextagError(f"{path}: expected a JSON object, found {type(doc).__name__}")
    if set(doc) - KEYS:
        raise DextagError(f"{path}: expected keys among {', '.join(sorted(KEYS))}, found {sorted(set(doc) - KEYS)}")
    if doc.get("schema") != SCHEMA:
        raise DextagError(f"{path}:schema: expected {SCHEMA!r}, found {doc.get('schema')!r}")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise DextagError(f"{path}:schema_version: expected {SCHEMA_VERSION}, found {doc.get('schema_version')!r}")
    if doc.get("parent") not in PARENTS:
        raise DextagError(f"{path}:parent: expected one of {', '.join(PARENTS)}, found {doc.get('parent')!r}")
    if "camera_in_parent" not in doc:
        raise DextagError(f"{path}:camera_in_parent: expected a 4x4 matrix, found none")
    T = check_rigid(doc["camera_in_parent"], str(path), "camera_in_parent")
    return CameraCalibration(doc["parent"], T, str(path))

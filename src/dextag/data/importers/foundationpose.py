"""Object poses as a camera + pose estimator gives them: FoundationPose-style per-frame 4x4 `ob_in_cam` files.

A pose directory (docs/deployment.md) holds one text file per camera frame, `<stem>.txt`, with the 4x4
object-in-camera transform (m; the camera's optical frame, OpenCV axes; 4 rows of 4 whitespace-separated
numbers, as FoundationPose's `np.savetxt(ob_in_cam/<id>.txt, pose)` writes them). A frame without a file is a
frame without an estimate (the importer interpolates short gaps and splits at long ones, as for any stream).
Time stamps, s on the camera's clock:
- `timestamps.txt` in the directory, one `<stem> <seconds>` per line, when present;
- else the stems are integers: nanoseconds (the RealSense capture time FoundationPose's readers name frames by).

`object_in_world(calibration, T)` maps (n,4,4) camera-frame poses to the table frame with a static camera's
extrinsics; `with_object_poses(streams, …)` puts them in place of a glove recording's object stream (device
`camera`, so `ImportConfig.clock_offsets["camera"]` applies) and `import_with_poses` is `dextag data import
--object-poses DIR… --camera-calibration FILE`.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import torch

from dextag import geometry
from dextag.data.camera_calibration import CameraCalibration, check_rigid, load_camera_calibration
from dextag.data.demo import Demo
from dextag.data.importers.wuji_glove import import_streams
from dextag.data.recording import Streams, read_recording
from dextag.errors import DextagError

STAMPS_FILE = "timestamps.txt"
MAX_POSE_FILE_BYTES = 4096  # 16 numbers in text: anything larger is not a pose file
MAX_FRAMES = 2_000_000
_STEM = re.compile(r"^[0-9]+$")


def _read_matrix(path: Path) -> np.ndarray:
    size = path.stat().st_size
    if size > MAX_POSE_FILE_BYTES:
        raise DextagError(f"{path}: expected a 4x4 pose text file under {MAX_POSE_FILE_BYTES} bytes, found {size}")
    try:
        values = [float(x) for x in path.read_text().split()]
    except (UnicodeDecodeError, ValueError) as err:
        raise DextagError(f"{path}: expected 16 numbers (a 4x4 ob_in_cam matrix), found {str(err)[:60]}") from None
    if len(values) != 16:
        raise DextagError(f"{path}: expected 16 numbers (a 4x4 ob_in_cam matrix), found {len(values)}")
    return check_rigid(np.array(values).reshape(4, 4), str(path), "ob_in_cam")


def _stamps(directory: Path, stems: list[str]) -> dict[str, float]:
    table = directory / STAMPS_FILE
    if table.exists():
        if table.stat().st_size > 64 * MAX_FRAMES:
            raise DextagError(f"{table}: expected at most {MAX_FRAMES} lines, found a larger file")
        out = {}
        for k, line in enumerate(table.read_text(errors="replace").splitlines()):
            parts = line.split()
            if not parts:
                continue
            try:
                stem, stamp = parts
                out[stem] = float(stamp)
                ok = np.isfinite(out[stem])
            except ValueError:
                ok = False
            if not ok:
                raise DextagError(f"{table}:line {k + 1}: expected '<frame> <seconds>', found {line[:40]!r}")
        missing = [s for s in stems if s not in out]
        if missing:
            raise DextagError(f"{table}: expected a time stamp for every pose file, found none for {missing[0]!r} "
                              f"({len(missing)} missing)")
        return out
    bad = [s for s in stems if not _STEM.match(s)]
    if bad:
        raise DextagError(f"{directory}/{bad[0]}.txt: expected an integer file name (nanoseconds) or a "
                          f"{STAMPS_FILE}, found neither")
    return {s: int(s) * 1e-9 for s in stems}


def read_pose_dir(directory: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (n,) s, increasing, and `ob_in_cam` (n,4,4) from a pose directory (module docstring)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise DextagError(f"{directory}: expected a directory of ob_in_cam pose files, found none")
    files = sorted(p for p in directory.iterdir() if p.suffix == ".txt" and p.name != STAMPS_FILE)
    if not files:
        raise DextagError(f"{directory}: expected ob_in_cam <frame>.txt files, found none")
    if len(files) > MAX_FRAMES:
        raise DextagError(f"{directory}: expected at most {MAX_FRAMES} pose files, found {len(files)}")
    stamps = _stamps(directory, [p.stem for p in files])
    t = np.array([stamps[p.stem] for p in files])
    order = np.argsort(t, kind="stable")
    t = t[order]
    if (np.diff(t) <= 0).any():
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise DextagError(f"{directory}: expected one pose per time stamp, found two at {t[k]:.9f} s")
    return t, np.stack([_read_matrix(files[i]) for i in order])


def write_pose_dir(directory: str | Path, stamps: np.ndarray, ob_in_cam: np.ndarray) -> Path:
    """Write poses as FoundationPose does (`<frame>.txt` each, `%.17g`: exact) with a `timestamps.txt` (exact
    seconds), for tests and fixtures."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    lines = []
    for k, (t, T) in enumerate(zip(np.asarray(stamps, np.float64), np.asarray(ob_in_cam))):
        np.savetxt(directory / f"{k:06d}.txt", T, fmt="%.17g")
        lines.append(f"{k:06d} {float(t)!r}")
    (directory / STAMPS_FILE).write_text("\n".join(lines) + "\n")
    return directory


def pose_to_matrix(pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """(n,3) m, (n,4) wxyz -> (n,4,4)."""
    T = np.tile(np.eye(4), (len(pos), 1, 1))
    T[:, :3, :3] = geometry.quat_to_mat(torch.from_numpy(np.asarray(quat, np.float64))).numpy()
    T[:, :3, 3] = pos
    return T


def matrix_to_pose(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n,4,4) -> (n,3) m, (n,4) wxyz (w >= 0)."""
    T = np.asarray(T, np.float64)
    return T[:, :3, 3].copy(), geometry.mat_to_quat(torch.from_numpy(T[:, :3, :3].copy())).numpy()


def object_in_world(calibration: CameraCalibration, ob_in_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n,4,4) camera-frame object poses -> table-frame (n,3) m, (n,4) wxyz, for a camera calibrated in `world`."""
    if calibration.parent != "world":
        raise DextagError(f"{calibration.path}:parent: expected 'world' (a static camera calibrated in the table "
                          f"frame) to place recorded object poses, found {calibration.parent!r}")
    return matrix_to_pose(calibration.camera_in_parent @ np.asarray(ob_in_cam, np.float64))


def with_object_poses(streams: Streams, t: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> Streams:
    """`streams` with its object stream replaced by (t (n,) s camera clock, pos (n,3), quat (n,4) wxyz)."""
    n = len(t)
    quat = np.where(quat[:, :1] < 0, -quat, quat)  # one hemisphere (slerp takes the short way anyway)
    return dataclasses.replace(streams, devices={**streams.devices, "object": "camera"}, object_t=np.asarray(t, float),
                               object_pos=pos, object_quat=quat, object_conf=np.ones(n), object_lost=np.zeros(n, bool))


def import_with_poses(recordings, pose_dirs, calibration_path: str | None, cfg, background, fmt: str, layout,
                      report: list[str]) -> list[Demo]:
    """Glove recordings whose object poses come from pose directories (one per recording, in order)."""
    if calibration_path is None:
        raise DextagError("dextag data import --object-poses: expected --camera-calibration FILE (the camera's "
                          "extrinsics in the table frame), found none")
    if len(pose_dirs) != len(recordings):
        raise DextagError(f"dextag data import --object-poses: expected one pose directory per recording "
                          f"({len(recordings)}), found {len(pose_dirs)}")
    calibration = load_camera_calibration(calibration_path)
    demos: list[Demo] = []
    for rec, directory in zip(recordings, pose_dirs):
        t, T = read_pose_dir(directory)
        pos, quat = object_in_world(calibration, T)
        streams = with_object_poses(read_recording(rec, fmt), t, pos, quat)
        demos += import_streams(streams, cfg, background, layout, where=f"{rec}+{directory}", report=report)
    return demos

"""Tactile sample points on the palm-facing surfaces of the simulated WUJI hand, and the glove pixel each feeds.

Correspondence (docs/architecture.md): `right_finger{i}_link2 -> f{i}_proximal`, `link3 -> f{i}_middle`,
`link4 -> f{i}_distal`; the palm body carries the four `palm_*` regions, split by position on the palm face.

Construction, per surface patch (one phalanx, or the palm face for all palm regions):
1. the patch gets a 2-D parametrisation (u along the hand towards the fingertips, v across it from the
   thumb side), and the region pixels' bounding box in the glove map is laid over it (row 0 = fingertip end,
   column 0 = thumb side, as in the glove layout);
2. the patch gets `max(n_pixels, area / area_per_point)` points, shared evenly over the region's pixels
   and placed inside each pixel's cell, so every region pixel is fed by >= 1 point at a near-uniform density;
3. a point's body-frame position lies on the collision primitive (capsules of robot-facts §1.11 on the
   volar half, +-60 deg around the volar direction, and over the fingertip cap; the +x faces of the palm
   boxes), moved `skin_offset` outwards along its normal.
The volar direction is +x of link3/link4 (the flexion joints turn about +y, so flexing moves the distal
end towards +x) and link3's +x seen from link2 for the proximal phalanx.

The default table (default layout and config) is stored as `points_default.csv` beside this module.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dextag.assets import wuji_constants as W
from dextag.constants import TACTILE_COLS
from dextag.errors import DextagError
from dextag.glove.layout import load_layout
from dextag.utils.atomic import atomic_path

DEFAULT_TABLE = Path(__file__).with_name("points_default.csv")
_LINK_OF_PHALANX = {"proximal": 2, "middle": 3, "distal": 4}
_PALM_REGIONS = ("palm_thenar", "palm_center", "palm_hypothenar", "palm_distal")


@dataclass(frozen=True)
class PointsConfig:
    """Sampling density and skin placement."""

    area_per_point: float = 20e-6  # m^2 of surface per point (-> 703 points with the default layout)
    skin_offset: float = 0.0005  # m outside the collision surface (a touching surface reads ~0)
    lateral_half_angle: float = math.radians(60)  # rad, volar arc covered on each phalanx
    tip_cap_angle: float = math.radians(60)  # rad, how far over the fingertip cap the distal patch reaches
    palm_z: tuple[float, float] = (-0.005, 0.090)  # m, palm frame, wrist end .. knuckles
    palm_y: tuple[float, float] = (0.033, -0.040)  # m, palm frame, thumb side .. little side


@dataclass(frozen=True)
class TactilePoints:
    """P sample points. Positions and normals in their body's frame (m, unit)."""

    body: np.ndarray  # (P,) str, body name
    pos: np.ndarray  # (P,3) m, body frame
    normal: np.ndarray  # (P,3) outward unit normal, body frame
    region: np.ndarray  # (P,) str, glove region name
    pixel: np.ndarray  # (P,) int, flat glove pixel 0..767 (row-major)

    def __len__(self) -> int:
        return len(self.pixel)

    @property
    def body_names(self) -> list[str]:
        """Distinct bodies in order of first appearance."""
        return list(dict.fromkeys(self.body.tolist()))


# --- patch surfaces: (u, v) in [0,1]^2 -> (pos (3,), normal (3,)) in the body frame ---------------------
def _rotate(quat, vec) -> np.ndarray:
    w, x, y, z = quat
    rot = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]) / (w * w + x * x + y * y + z * z)
    return rot @ np.asarray(vec, float)


def _link_rotation_in_palm(finger: int, link: int) -> np.ndarray:
    """(3,3) rotation of link `link` in the palm frame at q = 0."""
    rot = np.eye(3)
    for k in range(1, link + 1):
        quat = W.LINK1_POSE[finger][1] if k == 1 else W.LINK_POSE[finger][k][1]
        rot = rot @ np.column_stack([_rotate(quat, e) for e in np.eye(3)])
    return rot


class _PhalanxPatch:
    def __init__(self, finger: int, link: int, cfg: PointsConfig):
        kind = "thumb" if finger == 1 else "finger"
        ft = np.array(W.CAPSULE_FROMTO[(kind, link)])
        self.a, b = ft[:3], ft[3:]
        self.length = float(np.linalg.norm(b - self.a))
        self.axis = (b - self.a) / self.length
        self.radius = W.PHALANX_RADIUS
        volar = np.array([1.0, 0.0, 0.0]) if link > 2 else _rotate(W.LINK_POSE[finger][3][1], (1.0, 0.0, 0.0))
        volar -= self.axis * (volar @ self.axis)
        self.n = volar / np.linalg.norm(volar)
        t = np.cross(self.axis, self.n)
        thumb_side = _link_rotation_in_palm(finger, link).T @ np.array([0.0, 1.0, 0.0])
        self.t = t if t @ thumb_side >= 0 else -t
        self.cap = cfg.tip_cap_angle if link == 4 else 0.0
        self.half_angle = cfg.lateral_half_angle
        self.cfg = cfg
        self.extent = (self.length + self.radius * self.cap, 2 * self.radius * self.half_angle)  # (u, v) in m

    def surface(self, u: float, v: float) -> tuple[np.ndarray, np.ndarray]:
        s = u * self.extent[0]
        phi = self.half_angle * (1.0 - 2.0 * v)  # v = 0: thumb side
        around = math.cos(phi) * self.n + math.sin(phi) * self.t
        psi = max(0.0, s - self.length) / self.radius
        normal = math.cos(psi) * around + math.sin(psi) * self.axis
        centre = self.a + min(s, self.length) * self.axis
        return centre + (self.radius + self.cfg.skin_offset) * normal, normal


class _PalmPatch:
    def __init__(self, cfg: PointsConfig):
        self.cfg = cfg
        self.extent = (cfg.palm_z[1] - cfg.palm_z[0], abs(cfg.palm_y[0] - cfg.palm_y[1]))

    def surface(self, u: float, v: float) -> tuple[np.ndarray, np.ndarray]:
        z = self.cfg.palm_z[0] + u * (self.cfg.palm_z[1] - self.cfg.palm_z[0])
        y = self.cfg.palm_y[0] + v * (self.cfg.palm_y[1] - self.cfg.palm_y[0])
        lower_top = W.PALM_BOXES["palm_lower"][0][2] + W.PALM_BOXES["palm_lower"][1][2]
        centre, half = W.PALM_BOXES["palm_lower" if z <= lower_top else "palm_upper"]
        y = float(np.clip(y, centre[1] - half[1] + 0.001, centre[1] + half[1] - 0.001))
        normal = np.array([1.0, 0.0, 0.0])
        return np.array([centre[0] + half[0] + self.cfg.skin_offset, y, z]), normal


# --- assignment -----------------------------------------------------------------------------------------
def _sub_offsets(k: int, cell_u: float, cell_v: float) -> list[tuple[float, float]]:
    """k points spread over a unit cell, in a near-square sub-grid along its longer side."""
    nu = max(1, round(math.sqrt(k * cell_u / cell_v))) if cell_v > 0 else k
    nu = min(nu, k)
    nv = math.ceil(k / nu)
    cells = [((i + 0.5) / nu, (j + 0.5) / nv) for i in range(nu) for j in range(nv)]
    return cells[:k]


def _patch_points(patch, mask: np.ndarray, regions: np.ndarray, cfg: PointsConfig, out: dict, body: str):
    rows, cols = np.nonzero(mask)
    r0, r1, c0, c1 = rows.min(), rows.max(), cols.min(), cols.max()
    nrows, ncols = r1 - r0 + 1, c1 - c0 + 1
    cell_u, cell_v = patch.extent[0] / nrows, patch.extent[1] / ncols
    n_pix = len(rows)
    total = max(n_pix, round(n_pix * cell_u * cell_v / cfg.area_per_point))
    extra = total - n_pix * (total // n_pix)
    # the `extra` points beyond an even share go to evenly spaced pixels
    bonus = set(np.floor(np.arange(extra) * n_pix / extra).astype(int).tolist()) if extra else set()
    for i, (r, c) in enumerate(zip(rows, cols)):
        k = total // n_pix + (1 if i in bonus else 0)
        for du, dv in _sub_offsets(k, cell_u, cell_v):
            u = (r1 - r + du) / nrows  # 0 = proximal (bottom row), 1 = fingertip end (top row)
            v = (c - c0 + dv) / ncols  # 0 = thumb side
            pos, normal = patch.surface(u, v)
            out["body"].append(body)
            out["pos"].append(pos)
            out["normal"].append(normal)
            out["region"].append(regions[r, c])
            out["pixel"].append(int(r * TACTILE_COLS + c))


def tactile_points(layout=None, cfg: PointsConfig = PointsConfig()) -> TactilePoints:
    """Sample points for `layout` (a `GloveLayout`; default: the packaged glove layout)."""
    if layout is None:
        layout = load_layout()
    names = np.array(layout.region_names, dtype=object)
    region_of = np.where(layout.region_map >= 0, names[np.maximum(layout.region_map, 0)], None)
    out = {"body": [], "pos": [], "normal": [], "region": [], "pixel": []}
    palm_mask = np.zeros_like(layout.valid)
    for name in _PALM_REGIONS:
        palm_mask |= layout.regions[name]
    _patch_points(_PalmPatch(cfg), palm_mask, region_of, cfg, out, W.PALM_BODY)
    for finger in range(1, 6):
        for phalanx, link in _LINK_OF_PHALANX.items():
            mask = layout.regions[f"f{finger}_{phalanx}"]
            if not mask.any():
                raise DextagError(f"{layout.path}:regions/f{finger}_{phalanx}: expected at least one cell, found none")
            _patch_points(_PhalanxPatch(finger, link, cfg), mask, region_of, cfg, out,
                          f"right_finger{finger}_link{link}")
    return TactilePoints(
        body=np.array(out["body"]),
        pos=np.array(out["pos"], dtype=np.float64),
        normal=np.array(out["normal"], dtype=np.float64),
        region=np.array(out["region"]),
        pixel=np.array(out["pixel"], dtype=np.int64),
    )


# --- the table --------------------------------------------------------------------------------------------
_COLUMNS = ("body", "region", "pixel", "x", "y", "z", "nx", "ny", "nz")


def write_points_table(points: TactilePoints, path) -> None:
    """CSV with one row per point: body, region, pixel, x y z (m, body frame), nx ny nz (atomic)."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(_COLUMNS)
        for b, r, px, p, n in zip(points.body, points.region, points.pixel, points.pos, points.normal):
            writer.writerow([b, r, int(px), *(f"{x:.7f}" for x in p), *(f"{x:.6f}" for x in n)])


def load_points_table(path=DEFAULT_TABLE) -> TactilePoints:
    """Read a table written by `write_points_table`."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows or tuple(rows[0]) != _COLUMNS:
        raise DextagError(f"{path}:1: expected header {','.join(_COLUMNS)}, found {','.join(rows[0]) if rows else 'nothing'}")
    body = rows[1:]
    try:
        num = np.array([[float(x) for x in r[2:]] for r in body], dtype=np.float64).reshape(-1, 7)
    except ValueError as err:
        raise DextagError(f"{path}: expected numeric pixel/position/normal columns, found {err}") from None
    return TactilePoints(
        body=np.array([r[0] for r in body]),
        pos=num[:, 1:4],
        normal=num[:, 4:7],
        region=np.array([r[1] for r in body]),
        pixel=num[:, 0].astype(np.int64),
    )

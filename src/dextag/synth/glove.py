"""Glove sensor model: the human hand's volar-surface contacts rendered into the 24x32 glove layout.

Points on the skin (the volar half of every phalanx capsule, the fingertip caps, the palm face) carry a
glove region (`f{i}_{proximal,middle,distal}` = link2/3/4 of finger i, palm regions by position on the
palm face) and one pixel of that region, chosen by the point's position along/across the segment.
Per frame: normal force per point = `skin_stiffness` x penetration depth (N/m x m), summed per pixel,
then the sensor: saturating response `vmax (1 - exp(-gain F / f_sat))` with per-cell gains, neighbour
crosstalk, a background (per-cell offsets + self-contact at the creases that grows with finger curl),
Gaussian noise, and dead cells (reading -1). Units: the layout's (N), range `layout.value_range`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from dextag.geometry import quat_to_mat
from dextag.glove.layout import GloveLayout, load_layout
from dextag.synth.human_hand import HumanHand, body_frames

Tensor = torch.Tensor
F64 = torch.float64
PHALANX_REGION = {1: "proximal", 2: "middle", 3: "distal"}  # link index k-1 (link2..4) -> region suffix


@dataclass
class SkinPoints:
    """Tactile sample points of the human hand. body (P,) 0 palm / 1+4f+k; pos (P,3) body frame; pixel (P,)."""

    body: Tensor
    pos: Tensor
    pixel: Tensor  # flat index 0..767
    region: list[str]


def _region_cells(layout: GloveLayout, name: str) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.nonzero(layout.regions[name] & layout.valid)
    return rows, cols


def _pick_pixel(layout: GloveLayout, region: str, u_row: float, u_col: float) -> int:
    """The region's cell nearest to fractional (row, col) in its bounding box (0 = first row / col)."""
    rows, cols = _region_cells(layout, region)
    r = rows.min() + u_row * (rows.max() - rows.min())
    c = cols.min() + u_col * (cols.max() - cols.min())
    k = int(np.argmin((rows - r) ** 2 + (cols - c) ** 2))
    return int(rows[k] * layout.valid.shape[1] + cols[k])


def skin_points(hand: HumanHand, layout: GloveLayout | None = None, n_along: int = 6, n_around: int = 5) -> SkinPoints:
    """Sample the volar skin of `hand` and assign each point to a glove pixel."""
    layout = layout or load_layout()
    prims, chain = hand.prims, hand.chain
    fk0 = chain.fk(torch.zeros(1, 20, dtype=F64))
    rot0 = fk0.link_rot[0].reshape(20, 3, 3)
    bodies, pos, pixels, regions = [], [], [], []
    for c in range(len(prims.cap_body)):
        b = int(prims.cap_body[c])
        f, k = divmod(b - 1, 4)
        if k == 0:
            continue
        a, e, r = prims.cap_a[c], prims.cap_b[c], float(prims.cap_r[c])
        axis = (e - a) / (e - a).norm()
        if k == 1:  # link2's volar side is link3's +x (the next joint frame is turned about z)
            volar = quat_to_mat(chain.joint_quat[f, 2])[:, 0]
        else:
            volar = torch.tensor([1.0, 0.0, 0.0], dtype=F64)
        volar = volar - (volar @ axis) * axis
        volar = volar / volar.norm()
        lateral = torch.linalg.cross(axis, volar)
        # +u_col = toward the little finger: the palm's -y seen from this link at q = 0
        palm_y_local = rot0[b - 1].T @ torch.tensor([0.0, 1.0, 0.0], dtype=F64)
        sign = -1.0 if float(lateral @ palm_y_local) > 0 else 1.0
        region = f"f{f + 1}_{PHALANX_REGION[k]}"
        angles = np.linspace(-1.2, 1.2, n_around)
        for i, t in enumerate(np.linspace(0.0, 1.0, n_along)):
            for j, ang in enumerate(angles):
                p = a + t * (e - a) + r * (np.cos(ang) * volar + np.sin(ang) * lateral)
                bodies.append(b)
                pos.append(p)
                pixels.append(_pick_pixel(layout, region, 1.0 - t, (sign * ang / 1.2 + 1) / 2))
                regions.append(region)
        if k == 3:  # the fingertip cap, wrapping over the tip (a pinch often lands on the tip, not the pad)
            for ang in np.linspace(-0.9, 0.9, n_around):
                for tilt in (0.5, 1.0, 1.45):
                    d = np.cos(tilt) * volar + np.sin(tilt) * axis
                    d = d * np.cos(ang) + np.sin(ang) * lateral
                    bodies.append(b)
                    pos.append(e + r * d / d.norm())
                    pixels.append(_pick_pixel(layout, region, 0.0, (sign * ang / 0.9 + 1) / 2))
                    regions.append(region)
    # palm face (+x faces of the palm boxes), regions by position
    ys, zs = [], []
    for ci, (cen, half) in enumerate(zip(prims.box_center, prims.box_half)):
        for y in np.linspace(-1, 1, 9):
            for z in np.linspace(-1, 1, 7):
                p = cen + torch.tensor([1.0, y * 0.95, z * 0.95], dtype=F64) * half
                pos.append(p)
                bodies.append(0)
                ys.append(float(p[1]))
                zs.append(float(p[2]))
    ys, zs = np.array(ys), np.array(zs)
    yn = (ys - ys.min()) / (ys.max() - ys.min())
    zn = (zs - zs.min()) / (zs.max() - zs.min())
    for y, z in zip(yn, zn):
        if z > 0.62:
            region, ur, uc = "palm_distal", (1 - z) / 0.38, 1 - y
        elif y > 0.6:
            region, ur, uc = "palm_thenar", (0.62 - z) / 0.62, (1 - y) / 0.4
        elif y < 0.3:
            region, ur, uc = "palm_hypothenar", (0.62 - z) / 0.62, (0.3 - y) / 0.3
        else:
            region, ur, uc = "palm_center", (0.62 - z) / 0.62, (0.6 - y) / 0.3
        pixels.append(_pick_pixel(layout, region, float(np.clip(ur, 0, 1)), float(np.clip(uc, 0, 1))))
        regions.append(region)
    return SkinPoints(torch.tensor(bodies), torch.stack([torch.as_tensor(p, dtype=F64) for p in pos]),
                      torch.tensor(pixels), regions)


@dataclass(frozen=True)
class GloveConfig:
    """One glove's sensor properties. Forces in N, rates in Hz."""

    rate: float = 40.0  # glove frame rate
    skin_stiffness: float = 1500.0  # N/m per skin point (soft human pads)
    layer_margin: float = 0.0005  # m: the sensing layer is pressed from this gap on (= the truth's contact gap);
    # physically generated contacts are stiff (a hammer grasp sinks ~0.14 mm), so depth alone read nothing
    f_sat: float = 12.0  # N, saturation scale of one cell
    gain_std: float = 0.15  # per-cell gain variation
    crosstalk: float = 0.06  # fraction of the 4-neighbour mean leaking into a cell
    noise_std: float = 0.06  # N, additive
    noise_rel: float = 0.02  # x reading
    dead_fraction: float = 0.015  # cells that read -1
    offset_max: float = 0.35  # N, per-cell offsets are uniform in [0, offset_max]
    self_contact: float = 2.5  # N at full curl, at the crease cells


@dataclass
class GloveSensor:
    """A concrete glove (gains, offsets, dead cells drawn once per glove) for one human hand."""

    cfg: GloveConfig
    layout: GloveLayout
    points: SkinPoints
    gain: np.ndarray  # (24,32)
    offset: np.ndarray  # (24,32)
    dead: np.ndarray  # (24,32) bool
    crease: list[tuple[np.ndarray, np.ndarray]]  # per finger: (crease cell mask proximal, middle)

    @classmethod
    def build(cls, hand: HumanHand, cfg: GloveConfig, rng: np.random.Generator,
              layout: GloveLayout | None = None) -> "GloveSensor":
        layout = layout or load_layout()
        valid = layout.valid
        gain = np.clip(rng.normal(1.0, cfg.gain_std, valid.shape), 0.5, 1.6)
        offset = rng.uniform(0.0, cfg.offset_max, valid.shape) * valid
        dead = (rng.uniform(size=valid.shape) < cfg.dead_fraction) & valid
        crease = []
        for i in range(1, 6):
            masks = []
            for part in ("proximal", "middle"):
                rows, cols = _region_cells(layout, f"f{i}_{part}")
                m = np.zeros(valid.shape, bool)
                last = rows.max()  # the row at the joint below this segment (toward the palm)
                m[rows[rows >= last - 0], cols[rows >= last - 0]] = True
                masks.append(m)
            crease.append((masks[0], masks[1]))
        return cls(cfg, layout, skin_points(hand, layout), gain, offset, dead, crease)

    def forces(self, hand: HumanHand, obj, q: Tensor, wrist_pos: Tensor, wrist_rot: Tensor, obj_pos: Tensor,
               obj_rot: Tensor) -> np.ndarray:
        """Contact force per pixel (T,24,32), N, from skin compression: stiffness x (layer_margin - gap)."""
        fk = hand.chain.fk(q)
        bpos, brot = body_frames(fk, wrist_pos, wrist_rot)
        pts = bpos[:, self.points.body] + (brot[:, self.points.body] @ self.points.pos[None, :, :, None]).squeeze(-1)
        depth = (self.cfg.layer_margin - obj.sdf_world(pts, obj_pos, obj_rot)).clamp_min(0.0)  # (T,P)
        force = self.cfg.skin_stiffness * depth
        out = torch.zeros(len(q), 768, dtype=F64).index_add_(1, self.points.pixel, force)
        return out.reshape(-1, 24, 32).numpy()

    def background(self, q: np.ndarray) -> np.ndarray:
        """No-object response (T,24,32): offsets + self-contact at the creases, growing with each finger's curl."""
        q = np.asarray(q).reshape(-1, 5, 4)
        flex = np.clip((q[:, :, 0] + q[:, :, 2] + q[:, :, 3]) / 4.0, 0.0, 1.0)  # 0 open .. 1 fist
        bg = np.broadcast_to(self.offset, (len(q),) + self.offset.shape).copy()
        for f in range(5):
            prox, mid = self.crease[f]
            level = self.cfg.self_contact * np.clip(flex[:, f] - 0.35, 0, None)[:, None, None] ** 2 / 0.65 ** 2
            bg += level * (prox | mid)
        palm_d = self.layout.regions["palm_distal"]
        bg += 0.6 * self.cfg.self_contact * np.clip(flex[:, 1:].mean(1) - 0.5, 0, None)[:, None, None] * palm_d
        return bg

    def read(self, force: np.ndarray, q: np.ndarray, rng: np.random.Generator, noise_scale: float = 1.0) -> np.ndarray:
        """The raw glove maps (T,24,32) float32 for pixel forces `force` and hand joints `q` (T,20)."""
        c = self.cfg
        valid = self.layout.valid
        v = 30.0 * (1.0 - np.exp(-self.gain * force / c.f_sat))
        pad = np.pad(v, ((0, 0), (1, 1), (1, 1)))
        neigh = (pad[:, :-2, 1:-1] + pad[:, 2:, 1:-1] + pad[:, 1:-1, :-2] + pad[:, 1:-1, 2:]) / 4.0
        v = v + c.crosstalk * neigh * valid
        v = v + self.background(q)
        noise = rng.normal(0.0, 1.0, v.shape) * (c.noise_std + c.noise_rel * v) * noise_scale
        v = np.clip(v + noise, 0.0, 30.0)
        v = np.where(valid, v, np.nan)
        v[:, self.dead] = -1.0
        return v.astype(np.float32)

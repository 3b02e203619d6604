"""Signed distances of every part type against hand-computed values."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import torch

from dextag.geometry import quat_normalize, quat_to_mat
from dextag.tactile.sdf import SdfGrid, bounding_sphere, compile_parts, object_sdf, penetration_in_frames


@dataclass
class P:  # the shape of assets.objects.Part
    type: str
    size: tuple
    pos: tuple = (0.0, 0.0, 0.0)
    quat: tuple = (1.0, 0.0, 0.0, 0.0)
    grid: object = None


def _q(*pts):
    return torch.tensor(pts, dtype=torch.float64)


def test_sphere():
    d = object_sdf([P("sphere", (0.1,))], _q([0, 0, 0], [0.3, 0, 0], [0, 0.06, 0.08]))
    torch.testing.assert_close(d, _q(-0.1, 0.2, 0.0))


def test_capsule_along_z():
    parts = [P("capsule", (0.01, 0.05))]
    d = object_sdf(parts, _q([0.03, 0, 0], [0, 0, 0.08], [0, 0.005, 0.02], [0.03, 0.04, 0.09]))
    # side: 0.03-0.01; cap: 0.08-0.05-0.01; inside: 0.005-0.01; corner: |(0.03,0.04,0.04)|-0.01
    torch.testing.assert_close(d, _q(0.02, 0.02, -0.005, math.sqrt(0.03**2 + 0.04**2 + 0.04**2) - 0.01))


def test_cylinder_flat_caps():
    parts = [P("cylinder", (0.02, 0.05))]
    d = object_sdf(parts, _q([0.05, 0, 0], [0, 0, 0.06], [0.05, 0, 0.09], [0.0, 0.0, 0.0], [0.015, 0, 0.0]))
    torch.testing.assert_close(d, _q(0.03, 0.01, 0.05, -0.02, -0.005))


def test_box():
    parts = [P("box", (0.1, 0.2, 0.3))]
    d = object_sdf(parts, _q([0, 0, 0], [0.15, 0, 0], [0.13, 0.24, 0], [0.05, 0.0, 0.25]))
    torch.testing.assert_close(d, _q(-0.1, 0.05, 0.05, -0.05))


def test_rotated_and_offset_part():
    # capsule whose axis is rotated onto x (90 deg about y), centred at (1,0,0)
    s = math.sqrt(0.5)
    parts = [P("capsule", (0.01, 0.05), pos=(1.0, 0.0, 0.0), quat=(s, 0.0, s, 0.0))]
    d = object_sdf(parts, _q([1.08, 0, 0], [1.0, 0, 0.03], [1.0, 0, 0.0]))
    torch.testing.assert_close(d, _q(0.02, 0.02, -0.01))


def test_union_is_min_over_parts_and_batched_shape():
    parts = [P("sphere", (0.01,), pos=(-0.1, 0, 0)), P("box", (0.01, 0.01, 0.01), pos=(0.1, 0, 0))]
    pts = torch.zeros(4, 7, 3, dtype=torch.float64)
    pts[..., 0] = 0.05
    d = object_sdf(parts, pts)
    assert d.shape == (4, 7)
    torch.testing.assert_close(d, torch.full((4, 7), 0.04, dtype=torch.float64))


def _sphere_grid(radius=0.05, n=41, half=0.08):
    ax = np.linspace(-half, half, n)
    x, y, z = np.meshgrid(ax, ax, ax, indexing="ij")
    values = np.sqrt(x**2 + y**2 + z**2) - radius
    return SdfGrid(torch.tensor(values, dtype=torch.float32), torch.full((3,), -half), torch.full((3,), ax[1] - ax[0]))


def test_grid_trilinear_matches_analytic_sphere():
    grid = _sphere_grid()
    rng = np.random.default_rng(0)
    pts = torch.tensor(rng.uniform(-0.07, 0.07, (500, 3)))
    d_grid = object_sdf([P("grid", (), grid=grid)], pts)
    d_true = pts.norm(dim=-1) - 0.05
    assert (d_grid - d_true).abs().max().item() < 2e-3  # voxel 4 mm: trilinear error of a sphere's SDF


def test_grid_exact_at_voxels_and_outside_box(tmp_path):
    grid = _sphere_grid()
    path = tmp_path / "g.npz"
    np.savez(path, values=grid.values.numpy(), origin=grid.origin.numpy(), spacing=np.float32(grid.spacing[0]))
    part = P("grid", (), grid=str(path))
    assert object_sdf([part], _q([0.0, 0.0, 0.0])).item() == pytest.approx(-0.05, abs=1e-6)
    # 0.12 m on x: the box face is at 0.08 (value 0.03 there), plus 0.04 beyond the box
    assert object_sdf([part], _q([0.12, 0.0, 0.0])).item() == pytest.approx(0.07, abs=1e-5)


def test_grid_spanning_part_box_without_origin(tmp_path):
    grid = _sphere_grid()  # samples on [-0.08, 0.08]^3
    path = tmp_path / "g.npz"
    np.savez(path, sdf=grid.values.numpy())
    part = P("grid", (0.08, 0.08, 0.08), pos=(0.0, 0.0, 0.1), grid=str(path))
    d = object_sdf([part], _q([0.0, 0.0, 0.1], [0.0, 0.03, 0.1]))
    torch.testing.assert_close(d, _q(-0.05, -0.02), atol=2e-3, rtol=0)


def test_bad_parts_are_rejected(tmp_path):
    with pytest.raises(ValueError, match="expected type"):
        object_sdf([P("torus", (1.0,))], _q([0, 0, 0]))
    with pytest.raises(ValueError, match="positive size"):
        object_sdf([P("box", (0.1, 0.1))], _q([0, 0, 0]))
    with pytest.raises(ValueError, match="at least one"):
        object_sdf([], _q([0, 0, 0]))
    bad = tmp_path / "bad.npz"
    np.savez(bad, values=np.zeros((3, 3, 3)))
    with pytest.raises(ValueError, match="origin and spacing"):
        object_sdf([P("grid", (), grid=str(bad))], _q([0, 0, 0]))


def test_bounding_sphere_contains_parts():
    parts = [P("capsule", (0.01, 0.07)), P("box", (0.02, 0.02, 0.02), pos=(0, 0, 0.1))]
    c, r = bounding_sphere(parts)
    rng = np.random.default_rng(1)
    pts = torch.tensor(rng.uniform(-0.2, 0.2, (4000, 3)), dtype=torch.float32)
    inside = object_sdf(parts, pts) <= 0
    assert inside.any()
    assert ((pts[inside] - c).norm(dim=-1) <= r + 1e-6).all()


def test_penetration_in_frames_equals_relu_of_minus_sdf():
    """The sensor's fast path (frames composed per part, depth only) equals relu(-object_sdf) exactly."""
    gen = torch.Generator().manual_seed(3)
    s = math.sqrt(0.5)
    parts = [P("cylinder", (0.015, 0.05), quat=(s, 0.0, s, 0.0)), P("box", (0.02, 0.01, 0.03), pos=(0.0, 0.0, 0.04)),
             P("capsule", (0.01, 0.02), pos=(0.02, 0.0, 0.0)), P("sphere", (0.012,), pos=(-0.03, 0.01, 0.0)),
             P("grid", (), pos=(0.0, 0.02, -0.01), grid=_sphere_grid(0.02, 21, 0.03))]
    compiled = compile_parts(parts)
    k, c = 64, 16
    pts = torch.randn(k, c, 3, generator=gen) * 0.01
    rot = quat_to_mat(quat_normalize(torch.randn(k, 4, generator=gen)))
    origin = torch.randn(k, 3, generator=gen) * 0.02
    fast = penetration_in_frames(compiled, pts, rot, origin)
    p_obj = origin[:, None] + torch.einsum("kij,kcj->kci", rot, pts)
    slow = (-object_sdf(compiled, p_obj)).clamp_min(0.0)
    assert (slow > 0).sum() > 50
    torch.testing.assert_close(fast, slow, atol=1e-6, rtol=1e-5)

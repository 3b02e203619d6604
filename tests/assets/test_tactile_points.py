"""Tactile sample points (dextag.tactile.points): count, coverage, placement on the surfaces, saved table."""

import mujoco
import numpy as np
import pytest

from dextag.assets import wuji_constants as W
from dextag.assets.wuji_hand import build_hand
from dextag.glove.layout import load_layout
from dextag.tactile.points import DEFAULT_TABLE, PointsConfig, load_points_table, tactile_points, write_points_table
from dextag.tactile.points_plot import points_in_palm_frame


@pytest.fixture(scope="module")
def layout():
    return load_layout()


@pytest.fixture(scope="module")
def points(layout):
    return tactile_points(layout)


def test_count_and_fields(points):
    assert 600 <= len(points) <= 800
    n = len(points)
    assert points.pos.shape == points.normal.shape == (n, 3)
    assert points.body.shape == points.region.shape == points.pixel.shape == (n,)
    np.testing.assert_allclose(np.linalg.norm(points.normal, axis=1), 1.0, atol=1e-12)
    assert set(points.body_names) == {W.PALM_BODY} | {f"right_finger{f}_link{k}" for f in range(1, 6) for k in (2, 3, 4)}


def test_every_region_pixel_fed(points, layout):
    fed = np.bincount(points.pixel, minlength=768).reshape(24, 32)
    for name, mask in layout.regions.items():
        assert (fed[mask] >= 1).all(), name
    for i, pix in enumerate(layout.fingertip_pixels):
        assert (fed.reshape(-1)[pix] >= 1).all(), f"fingertip {i + 1}"
    assert fed[~layout.valid].sum() == 0


def test_pixel_in_its_region(points, layout):
    for region, pixel in zip(points.region, points.pixel):
        assert layout.regions[region].reshape(-1)[pixel]


def test_body_region_correspondence(points):
    link_of = {"proximal": 2, "middle": 3, "distal": 4}
    for body, region in zip(points.body, points.region):
        if region.startswith("palm"):
            assert body == W.PALM_BODY
        else:
            finger, phalanx = region[1], region.split("_")[1]
            assert body == f"right_finger{finger}_link{link_of[phalanx]}"


def _segment_distance(p, a, b):
    ab = b - a
    s = np.clip(((p - a) @ ab) / (ab @ ab), 0, 1)
    closest = a + s[:, None] * ab
    return np.linalg.norm(p - closest, axis=1), closest


def test_points_on_collision_surfaces(points):
    offset = PointsConfig().skin_offset
    for body in points.body_names:
        sel = points.body == body
        p, n = points.pos[sel], points.normal[sel]
        if body == W.PALM_BODY:
            faces = [c[0] + h[0] for c, h in W.PALM_BOXES.values()]
            assert all(min(abs(x - f - offset) for f in faces) < 1e-9 for x in p[:, 0])
            np.testing.assert_allclose(n, np.tile([1.0, 0, 0], (len(n), 1)))
            continue
        finger, link = int(body[12]), int(body[-1])
        ft = np.array(W.CAPSULE_FROMTO[("thumb" if finger == 1 else "finger", link)])
        dist, closest = _segment_distance(p, ft[:3], ft[3:])
        np.testing.assert_allclose(dist, W.PHALANX_RADIUS + offset, atol=1e-9)
        assert ((p - closest) * n).sum(axis=1).min() > 0  # outward


def test_normals_face_palmar_side(points):
    """At q = 0 every finger (2-5) point faces the palm side (+x palm) and none faces the back."""
    m = build_hand().compile()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    for body in points.body_names:
        if body.startswith("right_finger1") or body == W.PALM_BODY:
            continue
        sel = points.body == body
        rot = d.xmat[m.body(body).id].reshape(3, 3)
        assert (points.normal[sel] @ rot.T)[:, 0].min() > 0.2, body


def test_palm_frame_transform(points):
    """q = 0 FK: palm points stay put, distal points sit near their fingertip sites."""
    world = points_in_palm_frame(points)
    palm = points.body == W.PALM_BODY
    np.testing.assert_allclose(world[palm], points.pos[palm])
    tip_mm = np.array([(10.56, 125.41, 65.89), (-14.05, 43.00, 194.58), (-23.09, 7.46, 192.65),
                       (-19.42, -23.66, 187.16), (-11.98, -55.64, 175.42)]) / 1000
    for f in range(1, 6):
        sel = points.body == f"right_finger{f}_link4"
        assert np.linalg.norm(world[sel] - tip_mm[f - 1], axis=1).max() < 0.03


def test_default_table_matches(points, tmp_path):
    saved = load_points_table(DEFAULT_TABLE)
    assert (saved.body == points.body).all() and (saved.region == points.region).all()
    assert (saved.pixel == points.pixel).all()
    np.testing.assert_allclose(saved.pos, points.pos, atol=1e-7)
    np.testing.assert_allclose(saved.normal, points.normal, atol=1e-6)
    write_points_table(points, tmp_path / "p.csv")
    again = load_points_table(tmp_path / "p.csv")
    np.testing.assert_allclose(again.pos, points.pos, atol=1e-7)

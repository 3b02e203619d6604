"""Unit tests of the glove sensor, noise, human-hand and grasp models (hand-computed values)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dextag.errors import DextagError
from dextag.synth import noise
from dextag.synth.glove import GloveConfig, GloveSensor
from dextag.synth.grasp import posture
from dextag.synth.human_hand import HumanHand, HumanHandParams


@pytest.fixture(scope="module")
def hand():
    return HumanHand.build(HumanHandParams(scale=1.1))


def test_human_hand_is_scaled_wuji(hand):
    from dextag.kinematics.chain import HandChain

    robot = HandChain.wuji()
    torch.testing.assert_close(hand.chain.joint_pos, robot.joint_pos * 1.1, atol=1e-6, rtol=0)
    assert hand.pad_radius > 0.0075  # larger pads than the robot
    sampled = HumanHandParams.sample(np.random.default_rng(0))
    assert 1.05 <= sampled.scale <= 1.20


def test_glove_saturating_response_hand_computed(hand):
    cfg = GloveConfig(gain_std=0.0, crosstalk=0.0, noise_std=0.0, noise_rel=0.0, dead_fraction=0.0, offset_max=0.0)
    glove = GloveSensor.build(hand, cfg, np.random.default_rng(0))
    force = np.zeros((1, 24, 32))
    r, c = np.argwhere(glove.layout.valid)[0]
    force[0, r, c] = cfg.f_sat * np.log(2.0)  # 30 (1 - exp(-ln 2)) = 15
    out = glove.read(force, posture("open").numpy()[None], np.random.default_rng(0))
    assert out[0, r, c] == pytest.approx(15.0, abs=1e-4)
    assert np.isnan(out[0][~glove.layout.valid]).all()  # missing cells stay NaN


def test_glove_background_grows_with_curl_and_dead_cells_read_minus_one(hand):
    glove = GloveSensor.build(hand, GloveConfig(dead_fraction=0.05), np.random.default_rng(1))
    q = np.stack([posture("open").numpy(), posture("fist").numpy()])
    bg = glove.background(q)
    crease = glove.crease[1][0] | glove.crease[1][1]
    assert bg[1][crease].mean() > bg[0][crease].mean() + 1.0  # self-contact of a curled finger
    np.testing.assert_allclose(bg[0][glove.layout.valid], glove.offset[glove.layout.valid])  # open: offsets only
    out = glove.read(np.zeros((1, 24, 32)), q[:1], np.random.default_rng(0))
    assert glove.dead.any() and (out[0][glove.dead] == -1).all()


def test_skin_points_cover_every_region(hand):
    glove = GloveSensor.build(hand, GloveConfig(), np.random.default_rng(0))
    assert set(glove.points.region) == set(glove.layout.region_names)


def test_noise_levels():
    assert noise.noise_config("clean").emf_drift == 0.0
    assert noise.noise_config("high").obj_bias == pytest.approx(2 * noise.noise_config("paper").obj_bias)
    with pytest.raises(DextagError):
        noise.noise_config("extreme")
    rng = np.random.default_rng(0)
    t = np.linspace(0, 10, 500)
    d = noise.smooth_drift(t, (5, 3), 0.01, rng)
    assert 0.005 < np.sqrt((d ** 2).mean()) < 0.02  # RMS of the drift ~ its setting
    p, q, conf, lost = noise.object_estimate(np.zeros((300, 3)), np.tile([1.0, 0, 0, 0], (300, 1)),
                                             noise.noise_config("paper"), rng)
    assert not lost[0] and not lost[-1] and 0 < lost.mean() < 0.1


def test_contact_ik_pushes_fingers_out(hand):
    from dextag.assets.objects import get_object
    from dextag.synth.grasp import HandGeometry, contact_ik, hand_object_gaps
    from dextag.synth.object_geom import ObjectGeom

    obj = ObjectGeom.from_spec("stick", get_object("stick"))
    geom = HandGeometry.of(hand)
    q = posture("power")[None]
    eye = torch.eye(3, dtype=torch.float64)[None]
    zero = torch.zeros(1, 3, dtype=torch.float64)
    pos = torch.tensor([[0.05, 0.0, 0.12]], dtype=torch.float64)  # a stick across the curled fingers
    before, _ = hand_object_gaps(hand, geom, obj, q, zero, eye, pos, eye)
    assert before.min() < -0.005
    held = torch.zeros(1, 5, dtype=torch.bool)
    q2, _ = contact_ik(hand, geom, obj, q, pos, eye, hand.pad_chain.fk(q).tip_pos, held, iters=15)
    after, _ = hand_object_gaps(hand, geom, obj, q2, zero, eye, pos, eye)
    assert after.min() > before.min() + 0.004

"""OakInk2 importer on generated (synthetic) fixtures: frame counts, units and frame conversions
checked against the generator's known z-up ground truth."""

import math
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

from dextag.data import safe_pickle
from dextag.data.importers import mano
from dextag.data.importers.mano import palm_frame
from dextag.data.importers.oakink2 import (OAKINK2_FPS, Y_UP_TO_Z_UP, OakInk2Config, import_main, import_oakink2,
                                          list_primitives, resample, resample_quat)
from dextag.data.oakink2_fixtures import SYNTHETIC_SKELETON, write_fixture
from dextag.errors import DextagError
from dextag.geometry import axis_angle_to_quat, quat_angle, quat_apply, quat_to_mat

PER_CATEGORY = {"cup": 2, "spoon": 1, "stick": 1}


@pytest.fixture(scope="module")
def fixture(tmp_path_factory):
    root = tmp_path_factory.mktemp("oakink2")
    truth = write_fixture(root, per_category=PER_CATEGORY, seconds=1.5, seed=3)
    report = import_oakink2(OakInk2Config(root=root, objects="builtin"), progress=False)
    by_seq = {t.name: t for t in truth}
    return root, truth, report, by_seq


def _truth_for(demo, by_seq):
    (seq,) = [s for s in by_seq if f"seq__{demo.demo_id.split('_')[0]}" in s]
    return by_seq[seq]


def _truth_at(truth, t):
    """The generator's z-up truth of the right-hand primitive, interpolated at demo times t (s)."""
    fids = truth.mocap_frames
    t_src = (fids - truth.rh_interval[0]) / OAKINK2_FPS
    return {k: resample(t_src, getattr(truth, k), t) for k in ("object_pos", "wrist_pos")} | {
        "object_quat": resample_quat(t_src, truth.object_quat, t)}


def test_y_up_to_z_up_is_rz_minus_90_after_rx_plus_90():
    rx = quat_to_mat(axis_angle_to_quat(torch.tensor([math.pi / 2, 0.0, 0.0], dtype=torch.float64)))
    rz = quat_to_mat(axis_angle_to_quat(torch.tensor([0.0, 0.0, -math.pi / 2], dtype=torch.float64)))
    np.testing.assert_allclose(Y_UP_TO_Z_UP, (rz @ rx).numpy(), atol=1e-12)
    np.testing.assert_allclose(Y_UP_TO_Z_UP @ [0, 1, 0], [0, 0, 1])  # source up -> dextag up
    assert np.isclose(np.linalg.det(Y_UP_TO_Z_UP), 1.0)


def test_one_demo_per_right_hand_primitive_of_the_requested_categories(fixture):
    root, truth, report, _ = fixture
    assert report.skipped == []
    assert sorted(d.object for d in report.demos) == sorted(t.category for t in truth)  # no plate, no left hand
    assert all(d.source == "oakink2-synthetic-fixture" and d.tactile is None and d.tactile_raw is None
               for d in report.demos)
    assert set(report.catalogue) == set(PER_CATEGORY)
    sticks = list_primitives(root, ("stick",))
    assert [p.category for p in sticks] == ["stick"] and sticks[0].demo_id.endswith("_1")


def test_frame_count_and_rate(fixture):
    _, _, report, by_seq = fixture
    for demo in report.demos:
        truth = _truth_for(demo, by_seq)
        begin, end = truth.rh_interval
        assert demo.fps == 50.0
        assert demo.num_frames == math.floor((end - begin) / OAKINK2_FPS * 50.0 + 1e-9) + 1
        np.testing.assert_allclose(np.diff(demo.t), 1 / 50.0, atol=1e-12)
        np.testing.assert_allclose(demo.extras["source_frame"][[0, -1]], [begin, begin + demo.t[-1] * OAKINK2_FPS])


def test_object_and_wrist_match_the_known_transforms(fixture):
    """y-up file -> z-up world; table placement recovers z exactly, xy is moved to origin_xy (0, 0)."""
    _, _, report, by_seq = fixture
    for demo in report.demos:
        truth = _truth_for(demo, by_seq)
        ref = _truth_at(truth, demo.t)
        shift = np.r_[-ref["object_pos"][0, :2], 0.0]
        np.testing.assert_allclose(demo.object_pos, ref["object_pos"] + shift, atol=2e-5)  # m (float32 files)
        np.testing.assert_allclose(demo.wrist_pos, ref["wrist_pos"] + shift, atol=2e-5)
        angle = quat_angle(torch.as_tensor(demo.object_quat), torch.as_tensor(ref["object_quat"]))
        assert float(angle.max()) < 1e-4  # rad
        np.testing.assert_allclose(demo.object_pos[0], [0.0, 0.0, {"cup": 0.05, "spoon": 0.004, "stick": 0.012}
                                                        [demo.object]], atol=2e-5)  # resting on the table, m


def test_hand_frames_follow_the_wrist_convention(fixture):
    """Straight fingers at the first frame: tips at the skeleton's rest offsets in the palm frame,
    identity fingertip rotations, palmar normal (+x) pointing down for the top grasp."""
    _, _, report, _ = fixture
    rest = torch.as_tensor(SYNTHETIC_SKELETON.rest_joints)[None]
    rest_palm = quat_to_mat(palm_frame(rest))[0].numpy()
    distal = list(mano.MANO_DISTAL_JOINTS)
    rest_tips = SYNTHETIC_SKELETON.rest_joints[distal] + SYNTHETIC_SKELETON.tip_offsets
    expected = (rest_tips - SYNTHETIC_SKELETON.rest_joints[0]) @ rest_palm
    for demo in report.demos:
        np.testing.assert_allclose(demo.fingertip_pos[0], expected, atol=2e-5)
        np.testing.assert_allclose(np.abs(demo.fingertip_quat[0, :, 0]), 1.0, atol=1e-6)
        palmar = quat_apply(torch.as_tensor(demo.wrist_quat[0]), torch.tensor([1.0, 0, 0], dtype=torch.float64))
        assert float(palmar[2]) < -0.9999
        # thumb on the hand's +y side, fingers along +z (distal)
        assert (demo.fingertip_pos[0, :, 2] > 0.05).all() and demo.fingertip_pos[0, 0, 1] > demo.fingertip_pos[0, 4, 1]
        # closed fingers curl toward the palm side (+x in the wrist frame)
        assert (demo.fingertip_pos[-1, 1:, 0] > demo.fingertip_pos[0, 1:, 0] + 0.01).all()


def test_fingertip_object_distance_is_in_metres(fixture):
    _, _, report, _ = fixture
    for demo in report.demos:
        dist = demo.extras["fingertip_object_dist"]
        assert dist.shape == (demo.num_frames, 5)
        assert dist[0].min() > 0.08  # hand starts ~12 cm above
        assert dist[demo.num_frames // 2, 1:3].max() < 0.02  # index and middle on the object during the lift


def test_short_gap_is_interpolated_and_marked_long_gap_skips(fixture, tmp_path):
    root, truth, report, _ = fixture
    gapped = [t for t in truth if t.missing_object_frames]
    assert gapped
    demo = next(d for d in report.demos if f"seq__{d.demo_id.split('_')[0]}" in gapped[0].name)
    assert demo.extras["object_interpolated"].any() and demo.extras["object_interpolated"].sum() <= 3
    strict = import_oakink2(OakInk2Config(root=root, objects="builtin", max_gap_frames=2), progress=False)
    assert len(strict.demos) == len(report.demos) - 1
    assert len(strict.skipped) == 1 and "gaps of at most 2 frames, found 3" in strict.skipped[0]


def test_resampling_is_exact_on_linear_motion_and_constant_rate_rotation():
    t_src = np.arange(121) / OAKINK2_FPS
    t_dst = np.arange(51) / 50.0
    pos = np.stack([0.3 * t_src, -0.1 * t_src + 0.2, np.full_like(t_src, 0.05)], -1)
    np.testing.assert_allclose(resample(t_src, pos, t_dst), np.stack([0.3 * t_dst, -0.1 * t_dst + 0.2,
                                                                      np.full_like(t_dst, 0.05)], -1), atol=1e-12)
    rate = np.array([0.0, 0.0, 1.2])  # rad/s about z
    q_src = axis_angle_to_quat(torch.as_tensor(np.outer(t_src, rate))).numpy()
    q_ref = axis_angle_to_quat(torch.as_tensor(np.outer(t_dst, rate)))
    assert float(quat_angle(torch.as_tensor(resample_quat(t_src, q_src, t_dst)), q_ref).max()) < 1e-6


def test_mano_forward_kinematics_rotates_about_the_wrist():
    skel = SYNTHETIC_SKELETON
    pose = torch.zeros(2, 16, 4, dtype=torch.float64)
    pose[..., 0] = 1.0
    pose[1, 0] = axis_angle_to_quat(torch.tensor([0.0, 0.0, math.pi / 2], dtype=torch.float64))
    tsl = torch.tensor([[0.1, 0.2, 0.3], [0.0, 0.0, 0.0]], dtype=torch.float64)
    joints, rots, tips = mano.forward_kinematics(pose, tsl, skel)
    np.testing.assert_allclose(joints[0].numpy(), skel.rest_joints + [0.1, 0.2, 0.3], atol=1e-12)
    rz = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    np.testing.assert_allclose(joints[1].numpy(), (skel.rest_joints - skel.rest_joints[0]) @ rz.T + skel.rest_joints[0],
                               atol=1e-12)
    distal = list(mano.MANO_DISTAL_JOINTS)
    np.testing.assert_allclose(tips[0].numpy(), skel.rest_joints[distal] + skel.tip_offsets + [0.1, 0.2, 0.3], atol=1e-12)
    # a bent index knuckle moves only the index chain
    pose[0, 1] = axis_angle_to_quat(torch.tensor([0.0, 0.5, 0.0], dtype=torch.float64))
    bent = mano.forward_kinematics(pose, tsl, skel)[0][0].numpy()
    np.testing.assert_allclose(np.delete(bent, [2, 3], 0), np.delete(joints[0].numpy(), [2, 3], 0), atol=1e-12)
    assert np.linalg.norm(bent[2] - joints[0, 2].numpy()) > 0.005


def _fake_mano(path: Path) -> Path:
    """A MANO-shaped model whose regressed joints and tip vertices are the synthetic skeleton."""
    skel = SYNTHETIC_SKELETON
    v = np.zeros((778, 3))
    v[:16] = skel.rest_joints
    for vid, j, off in zip(mano.MANO_TIP_VERTICES, mano.MANO_DISTAL_JOINTS, skel.tip_offsets):
        v[vid] = skel.rest_joints[j] + off
    reg = np.zeros((16, 778))
    reg[np.arange(16), np.arange(16)] = 1.0
    np.savez(path, v_template=v, shapedirs=np.zeros((778, 3, 10)), J_regressor=reg)
    return path


def test_mano_model_path_gives_the_same_demos_as_fixture_keypoints(fixture, tmp_path):
    root, _, report, _ = fixture
    model = _fake_mano(tmp_path / "MANO_RIGHT.npz")
    with_mano = import_oakink2(OakInk2Config(root=root, objects="builtin", mano_model=model), progress=False)
    assert with_mano.keypoint_source == "mano"
    for a, b in zip(with_mano.demos, report.demos):
        for field in ("wrist_pos", "fingertip_pos", "object_pos"):
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), atol=2e-5)
        assert float(quat_angle(torch.as_tensor(a.wrist_quat), torch.as_tensor(b.wrist_quat)).max()) < 1e-4


def test_without_mano_model_or_fixture_keypoints_a_clear_error(fixture, tmp_path):
    root, _, _, _ = fixture
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(root, copy)
    for pkl in (copy / "anno_preview").glob("*.pkl"):
        anno = safe_pickle.load(pkl)
        anno.pop("dextag_synthetic_keypoints")
        pkl.write_bytes(pickle.dumps(anno))
    with pytest.raises(DextagError, match="expected a MANO model .*never downloads it"):
        import_oakink2(OakInk2Config(root=copy, objects="builtin"), progress=False)
    with pytest.raises(DextagError, match="MANO right-hand model .*found no such file"):
        import_oakink2(OakInk2Config(root=copy, objects="builtin", mano_model=tmp_path / "nope.npz"), progress=False)


def test_bad_inputs_are_one_line_errors(fixture, tmp_path):
    root, _, _, _ = fixture
    with pytest.raises(DextagError, match="expected an OakInk2 root folder"):
        import_oakink2(OakInk2Config(root=tmp_path / "none"), progress=False)
    with pytest.raises(DextagError, match="found none"):
        import_oakink2(OakInk2Config(root=root, categories=("teapot",)), progress=False)
    with pytest.raises(DextagError, match="millimetres"):
        import_oakink2(OakInk2Config(root=root, objects="builtin", mesh_scale=1000.0), progress=False)


def test_import_main_writes_a_valid_dataset(fixture, tmp_path, capsys):
    from dextag.cli import main as dextag_main
    from dextag.data.store import open_dataset

    root, truth, _, _ = fixture
    out = tmp_path / "oak.h5"
    assert import_main(["--root", str(root), "--out", str(out), "--objects", "builtin",
                        "--categories", "cup,stick"]) == 0
    ds = open_dataset(out)
    assert len(ds) == PER_CATEGORY["cup"] + PER_CATEGORY["stick"]
    assert {ds.load(i).object for i in ds.demo_ids} == {"cup", "stick"}
    assert dextag_main(["data", "validate", str(out)]) == 0

"""ReferenceSet: loading retargeted demos, padding, resampling to the control rate, windows, errors."""

import numpy as np
import pytest
import torch

from dextag.data.fixtures import example_demo
from dextag.envs.reference import ReferenceSet
from dextag.errors import DextagError


def reference_demo(demo_id, T, fps=50.0, seed=0):
    d = example_demo(demo_id, T=T, fps=fps, seed=seed)
    d.arm_qpos = np.linspace(0, 1, T)[:, None] * np.ones((1, 7))
    d.hand_qpos = np.linspace(0, 2, T)[:, None] * np.ones((1, 20))
    return d


def test_padding_lengths_and_windows():
    refs = ReferenceSet.from_demos([reference_demo("a", 10), reference_demo("b", 6)])
    assert refs.ids == ["a", "b"] and refs.lengths.tolist() == [10, 6]
    assert refs.joint_pos.shape == (2, 10, 27) and refs.tactile.shape == (2, 10, 768)
    assert bool(refs.has_tactile.all())
    # padding repeats the last frame
    torch.testing.assert_close(refs.joint_pos[1, 6:], refs.joint_pos[1, 5:6].expand(4, 27))
    # frame() clamps to the reference's own last frame
    f = refs.frame(torch.tensor([0, 1]), torch.tensor([3, 9]))
    torch.testing.assert_close(f["joint_pos"][1], refs.joint_pos[1, 5])
    torch.testing.assert_close(f["joint_pos"][0], refs.joint_pos[0, 3])
    w = refs.window(torch.tensor([0, 1]), torch.tensor([2, 2]), torch.tensor([2, 4, 6, 8]))
    assert w["object_pos"].shape == (2, 4, 3)
    torch.testing.assert_close(w["object_pos"][0, 1], refs.object_pos[0, 6])
    torch.testing.assert_close(w["object_pos"][1, 3], refs.object_pos[1, 5])  # 2 + 8 clamped to 5


def test_resampling_to_the_control_rate():
    d = reference_demo("a", 21, fps=100.0)  # 0.2 s at 100 Hz -> 11 frames at 50 Hz
    refs = ReferenceSet.from_demos([d])
    assert refs.lengths.tolist() == [11]
    # linear joints: frame k at 50 Hz = frame 2k at 100 Hz
    torch.testing.assert_close(refs.joint_pos[0, :, 0], torch.as_tensor(d.arm_qpos[::2, 0], dtype=torch.float32))
    q = refs.wrist_quat[0]
    torch.testing.assert_close(q, torch.as_tensor(d.wrist_quat[::2], dtype=torch.float32), atol=1e-6, rtol=1e-5)


def test_from_file_and_geometric_distances(tmp_path):
    from dextag.data.store import write_dataset

    path = tmp_path / "refs.h5"
    write_dataset(path, [reference_demo("a", 12), reference_demo("b", 8, seed=1)])
    refs = ReferenceSet.from_file(path)
    assert refs.ids == ["a", "b"] and refs.object == "pen"
    assert refs.fingertip_dist is not None and refs.fingertip_dist.shape == (2, 12, 5)
    assert torch.isfinite(refs.fingertip_dist).all()
    only = ReferenceSet.from_file(path, ids=["b"])
    assert only.ids == ["b"] and only.lengths.tolist() == [8]
    with pytest.raises(DextagError, match="unknown zz"):
        ReferenceSet.from_file(path, ids=["zz"])


def test_demo_without_retargeting_is_a_clear_error():
    d = example_demo("raw", T=5)
    with pytest.raises(DextagError, match="raw: expected a retargeted demo"):
        ReferenceSet.from_demos([d])
    with pytest.raises(DextagError, match="expected at least one"):
        ReferenceSet.from_demos([])


def test_file_without_references_is_a_clear_error(tmp_path):
    from dextag.data.store import write_dataset

    path = tmp_path / "raw.h5"
    write_dataset(path, [example_demo("a", T=5)])
    with pytest.raises(DextagError, match="found none of 1; run `dextag retarget` first"):
        ReferenceSet.from_file(path)


def test_retargeted_fingertip_targets_are_tracked_when_present():
    d = reference_demo("a", 6)
    d.extras["retarget_tip_target"] = 0.9 * d.fingertip_pos
    refs = ReferenceSet.from_demos([d])
    torch.testing.assert_close(refs.fingertip_local[0], torch.as_tensor(0.9 * d.fingertip_pos, dtype=torch.float32))
    plain = ReferenceSet.from_demos([reference_demo("b", 6)])
    torch.testing.assert_close(plain.fingertip_local[0],
                               torch.as_tensor(reference_demo("b", 6).fingertip_pos, dtype=torch.float32))


def test_unreachable_frames_are_not_start_frames():
    d = reference_demo("a", 8)
    d.extras["arm_unreachable"] = np.array([1, 1, 0, 0, 0, 1, 0, 0], np.int8)
    refs = ReferenceSet.from_demos([d, reference_demo("b", 5)])
    assert refs.start_ok[0].tolist() == [False, False, True, True, True, False, True, True]
    assert refs.start_ok[1, :5].all()


def test_retargeted_palm_is_the_reference_wrist_and_the_human_tips_keep_the_human_wrist():
    from dextag.assets.objects import get_object

    d = reference_demo("a", 6)
    plain = ReferenceSet.from_demos([d], object_parts=get_object("pen").parts)
    d.extras["retarget_wrist_pos"] = d.wrist_pos + np.array([0.0, 0.0, 0.02])
    moved = ReferenceSet.from_demos([d], object_parts=get_object("pen").parts)
    torch.testing.assert_close(moved.wrist_pos[0], torch.as_tensor(d.extras["retarget_wrist_pos"], dtype=torch.float32))
    # the geometric gate's label is the human (motion-capture) tips: unchanged by where the robot palm goes
    torch.testing.assert_close(moved.fingertip_dist, plain.fingertip_dist)


def test_phases_are_carried_at_the_control_rate():
    d = reference_demo("a", 21, fps=100.0)
    d.phase = np.repeat(np.arange(1, 4, dtype=np.int8), 7)  # 7 frames each of approach, pickup, reorient
    refs = ReferenceSet.from_demos([d, reference_demo("b", 6)])
    assert refs.phase.dtype == torch.long and refs.phase.shape == (2, 11)
    # nearest 100 Hz frame of each 50 Hz frame (2k): 0,2,4,6 -> 1; 8,10,12 -> 2; 14..20 -> 3
    assert refs.phase[0].tolist() == [1, 1, 1, 1, 2, 2, 2, 3, 3, 3, 3]
    assert refs.frame(torch.tensor([0]), torch.tensor([5]))["phase"].tolist() == [2]

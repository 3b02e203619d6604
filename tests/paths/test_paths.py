"""Path geometry: the stroke font, numpy rotation helpers, pose segments sampled at a fixed rate."""

import numpy as np
import pytest

from dextag.errors import DextagError
from dextag.paths.font import GLYPHS, glyph, layout_text
from dextag.paths.segments import Segment, quat_from_to, rotate_np, sample_segments


def test_font_covers_letters_and_digits_inside_the_glyph_box():
    assert set(GLYPHS) == set("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789")
    for c in GLYPHS:
        width, strokes = glyph(c)
        assert strokes, c
        for s in strokes:
            assert s.ndim == 2 and s.shape[1] == 2 and len(s) >= 2, c
            assert s[:, 1].min() >= -1e-9 and s[:, 1].max() <= 1 + 1e-9, c
            assert s[:, 0].min() >= -1e-9 and s[:, 0].max() <= width + 1e-9, c
    # curves are polylines through arc samples at <= 10 degrees: O is a closed 36-gon
    (o,) = glyph("O")[1]
    assert len(o) == 37 and np.allclose(o[0], o[-1])
    assert np.allclose(np.hypot((o[:, 0] - 0.4) / 0.4, (o[:, 1] - 0.5) / 0.5), 1.0)


def test_layout_spaces_letters_and_rejects_unknown_characters():
    strokes, width = layout_text("HI")
    # H is 0.6 wide, gap 0.25, I is 0.3 wide -> 1.15
    assert width == pytest.approx(1.15)
    assert len(strokes) == 3 + 3
    assert min(s[:, 0].min() for s in strokes[3:]) == pytest.approx(0.85)
    with pytest.raises(DextagError, match="found '!'"):
        layout_text("HI!")
    with pytest.raises(DextagError):
        layout_text("   ")


def test_quat_from_to_hand_values():
    q = quat_from_to([1, 0, 0], [0, 1, 0])  # +90 deg about z
    np.testing.assert_allclose(q, [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], atol=1e-12)
    q = quat_from_to([0, 0, 1], [0, 0, -1])  # 180 deg, any perpendicular axis
    np.testing.assert_allclose(rotate_np(q, np.array([0.0, 0, 1])), [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(quat_from_to([0, 1, 0], [0, 2, 0]), [1, 0, 0, 0])


def test_sample_segments_counts_profiles_and_phases():
    q = np.array([1.0, 0, 0, 0])
    segs = [Segment(np.array([0.0, 0, 0]), q, 0.1, "approach"),
            Segment(np.array([1.0, 0, 0]), q, 0.4, "functional", "linear", pen_down=True)]
    tr = sample_segments([0, 0, 0], q, segs, fps=10.0, kind="test")
    assert len(tr) == 1 + 1 + 4
    np.testing.assert_allclose(tr.object_pos[:, 0], [0, 0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(tr.t, np.arange(6) / 10.0)
    assert tr.phase.tolist() == [0, 0, 3, 3, 3, 3]
    assert tr.pen_down.tolist() == [False, True, True, True, True, True]  # frame 1 starts the stroke
    # minimum-jerk profile: halfway in time is halfway in space, starts and ends slowly
    segs = [Segment(np.array([1.0, 0, 0]), q, 1.0, "pickup")]
    tr = sample_segments([0, 0, 0], q, segs, fps=10.0, kind="test")
    assert tr.object_pos[5, 0] == pytest.approx(0.5)
    assert tr.object_pos[1, 0] == pytest.approx(0.1**3 * (10 - 1.5 + 0.06))

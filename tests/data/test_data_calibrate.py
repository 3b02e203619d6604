import numpy as np

from dextag.data.calibrate import background, correct


def test_background_is_pixelwise_max_ignoring_masked():
    valid = np.ones((24, 32), bool)
    valid[0, 0] = False
    maps = np.zeros((3, 24, 32), np.float32)
    maps[0, 5, 5], maps[1, 5, 5], maps[2, 5, 5] = 1.0, 3.0, 2.0
    maps[1, 6, 6] = np.nan  # masked reading: ignored
    maps[0, 6, 6], maps[2, 6, 6] = 0.5, 0.25
    maps[:, 0, 0] = 9.0  # missing cell: ignored
    bg = background(maps, valid)
    assert bg.dtype == np.float32 and bg.shape == (24, 32)
    assert bg[5, 5] == 3.0 and bg[6, 6] == 0.5 and bg[0, 0] == 0.0 and bg[10, 10] == 0.0


def test_correct_subtracts_and_clamps():
    valid = np.ones((24, 32), bool)
    valid[0, 1] = False
    bg = np.zeros((24, 32), np.float32)
    bg[2, 2] = 1.5
    raw = np.zeros((2, 24, 32), np.float32)
    raw[0, 2, 2], raw[1, 2, 2] = 1.0, 4.0  # below background -> 0; above -> 2.5
    raw[0, 3, 3] = np.nan
    raw[:, 0, 1] = 7.0
    out = correct(raw, bg, valid)
    assert out[0, 2, 2] == 0.0 and out[1, 2, 2] == 2.5
    assert out[0, 3, 3] == 0.0 and (out[:, 0, 1] == 0).all()
    assert (out >= 0).all() and out.dtype == np.float32

"""Hand-computed checks of every tactile formula (paper eqs. peak normalisation, blur, r_tac, g_i, r_prox)."""

from __future__ import annotations

import math

import pytest
import torch

from dextag.tactile import (
    blur_map,
    fingertip_gates,
    geometric_gates,
    normalize_map,
    proximity_reward,
    similarity_reward,
)
from dextag.tactile.maps import gaussian_kernel, similarity_error

# 3x3 Gaussian, sigma = 1: weights exp(0), exp(-1/2) (edge), exp(-1) (corner), normalised by their sum.
_S = 1 + 4 * math.exp(-0.5) + 4 * math.exp(-1.0)
W0, WE, WC = 1 / _S, math.exp(-0.5) / _S, math.exp(-1.0) / _S


def _map(**pixels) -> torch.Tensor:
    m = torch.zeros(24, 32)
    for key, v in pixels.items():
        r, c = (int(s) for s in key[1:].split("_"))
        m[r, c] = v
    return m


# --- normalize_map -------------------------------------------------------------------------------
def test_normalize_divides_by_peak_then_sqrt():
    x = _map(p3_4=4.0, p10_10=1.0, p0_0=0.04)
    n = normalize_map(x)
    assert n[3, 4].item() == pytest.approx(1.0)
    assert n[10, 10].item() == pytest.approx(0.5)  # sqrt(1/4)
    assert n[0, 0].item() == pytest.approx(0.1)  # sqrt(0.04/4)
    assert n.sum().item() == pytest.approx(1.6)


def test_normalize_floor_of_one_keeps_weak_maps_weak():
    x = _map(p5_5=0.25, p6_6=0.09)  # peak 0.25 < 1: divide by 1, not by 0.25
    n = normalize_map(x)
    assert n[5, 5].item() == pytest.approx(0.5)
    assert n[6, 6].item() == pytest.approx(0.3)


def test_normalize_empty_map_is_zero_and_finite():
    n = normalize_map(torch.zeros(3, 24, 32))
    assert torch.equal(n, torch.zeros(3, 24, 32))


def test_normalize_clips_negative_values():
    x = _map(p1_1=-2.0, p2_2=9.0)
    n = normalize_map(x)
    assert n[1, 1].item() == 0.0 and n[2, 2].item() == pytest.approx(1.0)


def test_normalize_flat_and_2d_agree_and_keep_layout():
    x = torch.rand(2, 5, 24, 32) * 3
    n2 = normalize_map(x)
    nf = normalize_map(x.reshape(2, 5, 768))
    assert n2.shape == (2, 5, 24, 32) and nf.shape == (2, 5, 768)
    torch.testing.assert_close(n2.reshape(2, 5, 768), nf)


def test_normalize_is_per_map_in_a_batch():
    x = torch.stack([_map(p0_1=2.0), _map(p0_1=0.5)])
    n = normalize_map(x)
    assert n[0, 0, 1].item() == pytest.approx(1.0)
    assert n[1, 0, 1].item() == pytest.approx(math.sqrt(0.5))


def test_bad_shape_is_rejected():
    with pytest.raises(ValueError, match="24, 32"):
        normalize_map(torch.zeros(4, 100))


# --- blur_map -------------------------------------------------------------------------------------
def test_kernel_weights_by_hand():
    k = gaussian_kernel(1.0)
    assert k.shape == (3, 3)
    assert k[1, 1].item() == pytest.approx(W0, rel=1e-6)  # 0.20418
    assert k[0, 1].item() == pytest.approx(WE, rel=1e-6)  # 0.12384
    assert k[0, 0].item() == pytest.approx(WC, rel=1e-6)  # 0.07511
    assert k.sum().item() == pytest.approx(1.0)


def test_blur_of_interior_delta_is_the_kernel():
    out = blur_map(_map(p10_12=1.0))
    assert out[10, 12].item() == pytest.approx(W0, rel=1e-5)
    assert out[9, 12].item() == pytest.approx(WE, rel=1e-5)
    assert out[11, 13].item() == pytest.approx(WC, rel=1e-5)
    assert out[8, 12].item() == 0.0
    assert out.sum().item() == pytest.approx(1.0, rel=1e-5)


def test_blur_zero_padding_at_corner_and_edge():
    ones = blur_map(torch.ones(24, 32))
    assert ones[12, 16].item() == pytest.approx(1.0, rel=1e-5)
    assert ones[0, 0].item() == pytest.approx(W0 + 2 * WE + WC, rel=1e-5)  # 4 of 9 cells inside
    assert ones[0, 5].item() == pytest.approx(W0 + 3 * WE + 2 * WC, rel=1e-5)  # 6 of 9 cells inside
    corner_delta = blur_map(_map(p23_31=1.0))
    assert corner_delta.sum().item() == pytest.approx(W0 + 2 * WE + WC, rel=1e-5)


def test_blur_flat_input_keeps_flat_layout_and_batches():
    x = torch.rand(4, 768)
    out = blur_map(x)
    assert out.shape == (4, 768)
    torch.testing.assert_close(out.reshape(4, 24, 32), blur_map(x.reshape(4, 24, 32)))


# --- similarity_reward ----------------------------------------------------------------------------
def test_identical_maps_give_reward_one():
    x = torch.rand(3, 24, 32) * 5
    torch.testing.assert_close(similarity_reward(x, x), torch.ones(3))


def test_identical_up_to_scale_above_floor_give_reward_one():
    x = torch.rand(24, 32) * 2 + 1.0  # peak > 1: normalisation removes the scale
    assert similarity_reward(x * 7.0, x).item() == pytest.approx(1.0, abs=1e-6)


def test_single_pixel_against_empty_map():
    # N(ref) is a unit delta; its blur sums to 1 (interior) -> E = 1/768 (mean over 768 pixels).
    ref = _map(p10_10=5.0)
    sim = torch.zeros(24, 32)
    assert similarity_error(sim, ref).item() == pytest.approx(1 / 768, rel=1e-5)
    assert similarity_reward(sim, ref).item() == pytest.approx(math.exp(-4.0 / 768), rel=1e-6)
    assert similarity_reward(sim, ref, k=100.0).item() == pytest.approx(math.exp(-100.0 / 768), rel=1e-5)


def test_full_map_against_empty_map_uses_mean_of_blurred_ones():
    # sum of the zero-padded blur of an all-ones 24x32 map, by kernel offset:
    total = W0 * 768 + WE * (2 * 24 * 31 + 2 * 23 * 32) + WC * (4 * 23 * 31)
    e = similarity_error(torch.zeros(768), torch.full((768,), 3.0)).item()
    assert e == pytest.approx(total / 768, rel=1e-5)
    assert similarity_reward(torch.zeros(768), torch.full((768,), 3.0)).item() == pytest.approx(
        math.exp(-4.0 * total / 768), rel=1e-5)


def test_both_empty_maps_give_reward_one():
    assert similarity_reward(torch.zeros(2, 768), torch.zeros(2, 24, 32)).tolist() == [1.0, 1.0]


# --- gates and proximity --------------------------------------------------------------------------
FAKE_LAYOUT = [[0, 1], [40], [100, 101, 102], [700], [766, 767]]


class _Layout:
    fingertip_pixels = [torch.tensor(s).numpy() for s in FAKE_LAYOUT]


def test_fingertip_gates_from_pixel_sets():
    ref = torch.zeros(3, 768)
    ref[0, 101] = 0.5
    ref[1, 1] = 2.0
    ref[1, 767] = 1e-3
    ref[2, 40] = -1.0  # negative reads as no contact
    ref[2, 41] = 9.0  # outside every fingertip set
    g = fingertip_gates(ref, _Layout())
    assert g.dtype == torch.bool and g.shape == (3, 5)
    assert g.tolist() == [[False, False, True, False, False],
                          [True, False, False, False, True],
                          [False, False, False, False, False]]
    g2 = fingertip_gates(ref.reshape(3, 24, 32), FAKE_LAYOUT)
    assert torch.equal(g, g2)


def test_fingertip_gates_reject_wrong_layout():
    with pytest.raises(ValueError, match="5 fingertip"):
        fingertip_gates(torch.zeros(768), [[0], [1]])
    with pytest.raises(ValueError, match="fingertip 2"):
        fingertip_gates(torch.zeros(768), [[0], [800], [1], [2], [3]])


def test_proximity_reward_by_hand():
    d = torch.tensor([[-0.01, 0.0, 0.01, 0.02, 1.0]])
    g = torch.tensor([[True, True, True, False, True]])
    expected = 1 + 1 + math.exp(-0.5) + 0 + math.exp(-50.0)
    assert proximity_reward(d, g).item() == pytest.approx(expected, rel=1e-6)
    assert proximity_reward(d, g, k=10.0).item() == pytest.approx(1 + 1 + math.exp(-0.1) + math.exp(-10), rel=1e-6)


def test_proximity_negative_distance_counts_as_contact():
    d = torch.full((2, 5), -0.005)
    assert proximity_reward(d, torch.ones(2, 5, dtype=torch.bool)).tolist() == [5.0, 5.0]


def test_proximity_all_zero_gates_is_zero():
    d = torch.zeros(4, 5)
    assert torch.equal(proximity_reward(d, torch.zeros(4, 5, dtype=torch.bool)), torch.zeros(4))


def test_proximity_float_gates_and_shape_check():
    d = torch.tensor([0.02, 0.02, 0.0, 0.0, 0.0])
    assert proximity_reward(d, torch.tensor([1.0, 0, 0, 0, 0])).item() == pytest.approx(math.exp(-1.0))
    with pytest.raises(ValueError, match="5"):
        proximity_reward(torch.zeros(4), torch.zeros(4))


def test_geometric_gates_threshold_20mm():
    d = torch.tensor([0.019, 0.02, 0.021, -0.01, 0.5])
    assert geometric_gates(d).tolist() == [True, False, False, True, False]
    assert geometric_gates(d, threshold=0.03).tolist() == [True, True, True, True, False]


def test_separable_blur_equals_2d_convolution_and_inputs_are_untouched():
    x = torch.rand(7, 3, 24, 32)
    keep = x.clone()
    ref = torch.nn.functional.conv2d(x.reshape(-1, 1, 24, 32), gaussian_kernel()[None, None], padding=1)
    torch.testing.assert_close(blur_map(x), ref.reshape(7, 3, 24, 32), atol=1e-6, rtol=0)
    normalize_map(x)
    similarity_reward(x, x.flip(0))
    assert torch.equal(x, keep)

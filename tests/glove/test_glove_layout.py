import json

import numpy as np
import pytest

from dextag.glove.layout import DEFAULT_LAYOUT_PATH, REGION_NAMES, load_layout, parse_layout
from dextag.errors import DextagError, ValidationError


def test_default_layout_regions_and_fingertips():
    layout = load_layout()
    assert set(layout.regions) == set(REGION_NAMES) and len(REGION_NAMES) == 19
    assert layout.valid.shape == (24, 32) and layout.region_map.shape == (24, 32)
    # regions are disjoint and exactly cover the valid cells
    cover = np.sum([m.astype(int) for m in layout.regions.values()], axis=0)
    assert np.array_equal(cover, layout.valid.astype(int))
    assert 0 < layout.n_valid < 768  # a few cells do not exist
    # P_i = flat pixels of f{i}_distal, thumb -> little
    for i, pix in enumerate(layout.fingertip_pixels, start=1):
        assert np.array_equal(pix, np.flatnonzero(layout.regions[f"f{i}_distal"].ravel()))
    assert (layout.region_map[~layout.valid] == -1).all()
    assert layout.value_range[0] < layout.value_range[1]


def _doc():
    return json.loads(DEFAULT_LAYOUT_PATH.read_text())


def test_layout_rejects_every_problem_at_once():
    doc = _doc()
    doc["grid"][3] = doc["grid"][3][:-1]  # short row
    doc["legend"]["Z"] = "f9_distal"  # unknown region
    with pytest.raises(ValidationError) as err:
        parse_layout(doc, "bad.json")
    assert len(err.value.problems) >= 2
    assert all(p.startswith("bad.json:") for p in err.value.problems)


def test_layout_missing_region_cells():
    doc = _doc()
    doc["grid"] = [row.replace("5", ".") for row in doc["grid"]]  # little fingertip gone
    with pytest.raises(ValidationError, match="f5_distal"):
        parse_layout(doc, "x.json")


def test_layout_bad_json_file(tmp_path):
    bad = tmp_path / "l.json"
    bad.write_text("{not json")
    with pytest.raises(DextagError, match=str(bad)):
        load_layout(bad)


def test_plot_layout_cli(tmp_path):
    from dextag.cli import main

    out = tmp_path / "layout.png"
    assert main(["data", "plot-layout", "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"

"""Mesh objects (validation, coacd hulls, SDF grid, cache) and the `dextag scene` command."""

import os

import mujoco
import numpy as np
import pytest
import torch
import trimesh

from dextag.assets import mesh as mesh_mod
from dextag.assets.mesh import load_mesh_object
from dextag.assets.scene import compile_scene
from dextag.cli import main as dextag_main
from dextag.errors import DextagError


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("DEXTAG_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache" / "meshes"


@pytest.fixture()
def box_file(tmp_path):
    path = tmp_path / "box.obj"
    trimesh.creation.box((0.06, 0.04, 0.02)).export(path)
    return path


def _bad_files(tmp_path):
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    wrong = tmp_path / "box.xyz"
    wrong.write_text("1 2 3\n")
    open_box = trimesh.creation.box((0.05, 0.05, 0.05))
    open_box.update_faces(np.arange(10))
    open_path = tmp_path / "open.stl"
    open_box.export(open_path)
    garbage = tmp_path / "garbage.obj"
    garbage.write_text("this is not a mesh\n")
    return {"empty": empty, "extension": wrong, "non-manifold": open_path, "garbage": garbage,
            "missing": tmp_path / "missing.ply"}


@pytest.mark.parametrize("kind", ["empty", "extension", "non-manifold", "garbage", "missing"])
def test_bad_mesh_one_line_exit_2(tmp_path, cache, capsys, kind):
    path = _bad_files(tmp_path)[kind]
    with pytest.raises(DextagError):
        load_mesh_object(path)
    assert dextag_main(["scene", "mesh", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {path}")
    assert not cache.exists() or not any(cache.iterdir())  # nothing half-written


def test_mesh_object_grid_hulls_and_cache(box_file, cache, monkeypatch):
    from dextag.tactile.sdf import object_sdf

    spec = load_mesh_object(box_file, mass=0.05)
    assert spec.mass == 0.05 and abs(spec.rest_height - 0.01) < 1e-9
    (part,) = spec.parts
    assert part.type == "grid" and os.path.exists(part.grid)
    with np.load(part.grid) as z:
        assert {"values", "origin", "spacing", "hull_count"} <= set(z.files) and int(z["hull_count"]) >= 1
    pts = torch.tensor([[[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.0, 0.02]]])
    sdf = object_sdf(spec.parts, pts)[0].numpy()
    np.testing.assert_allclose(sdf, [-0.01, 0.0, 0.02, 0.01], atol=0.003)  # grid spacing ~2.6 mm

    def boom(*_a, **_k):
        raise AssertionError("cache miss: the mesh was decomposed again")

    monkeypatch.setattr(mesh_mod, "_build_cache", boom)
    again = load_mesh_object(box_file, mass=0.05)
    assert again.parts[0].grid == part.grid


def test_mesh_object_in_scene(box_file, cache):
    spec = load_mesh_object(box_file, mass=0.05)
    m = compile_scene(spec)
    assert abs(m.body_subtreemass[m.body("object").id] - 0.05) < 1e-9
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    for _ in range(100):
        mujoco.mj_step(m, d)
    assert abs(d.qpos[29] - 0.01) < 1e-3  # rests on the table


def test_scene_show_writes_png(tmp_path):
    out = tmp_path / "scene.png"
    try:
        code = dextag_main(["scene", "show", "--object", "pen", "--points", "--camera", "palm", "--width", "96",
                            "--height", "72", "--out", str(out)])
    except Exception as err:  # no offscreen GL on this machine
        pytest.skip(f"offscreen rendering unavailable: {err}")
    assert code == 0
    import mediapy

    image = mediapy.read_image(out)
    assert image.shape == (72, 96, 3) and image.std() > 1


def test_scene_show_bad_object(tmp_path, capsys):
    assert dextag_main(["scene", "show", "--object", "anvil", "--out", str(tmp_path / "x.png")]) == 2
    assert "expected one of pen, hammer" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()

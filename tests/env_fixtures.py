"""Shared fixtures: the real pen scene on the CPU backend, hold references, a small tactile sensor."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from dextag.envs.reference import ReferenceSet
from dextag.envs.config import TrackingEnvConfig
from dextag.envs.scene import joint1_pivot
from dextag.envs.tracking import TrackingEnv


@pytest.fixture(scope="session")
def pen_scene():
    from dextag.assets.objects import get_object
    from dextag.assets.scene import build_scene
    from dextag.sim.model import prepare_model

    obj = get_object("pen")
    return SimpleNamespace(obj=obj, sim_model=prepare_model(build_scene(obj)))


def simple_sensor(obj, body_names):
    """A tactile sensor with one point at each hand body's origin (stands in for dextag.tactile.points)."""
    from dextag.tactile.sensor import TactileSensor

    pts = SimpleNamespace(body=list(body_names), pos=np.zeros((len(body_names), 3)),
                          pixel=np.arange(len(body_names)) * 7)
    return TactileSensor(pts, obj, body_names=body_names)


@pytest.fixture(scope="session")
def home_state(pen_scene):
    from dextag.sim.backend import make_backend

    be = make_backend("cpu", pen_scene.sim_model, 1, 4, object_parts=pen_scene.obj.parts, nthread=1)
    return be.state()


@pytest.fixture
def hold_refs(home_state, pen_scene):
    """hold_refs(m=2, length=20): m references holding the scene's home pose."""
    return lambda m=2, length=20: _hold_refs(home_state, pen_scene, m, length)


@pytest.fixture
def make_env(pen_scene):
    """make_env(refs, **cfg): a TrackingEnv on the pen scene with a fresh CPU backend."""
    return lambda refs, **kw: _make_env(pen_scene, refs, **kw)


def _hold_refs(home_state, pen_scene, m=2, length=20):
    s = home_state.index(torch.zeros(m, dtype=torch.long))
    return ReferenceSet.hold(s, "pen", length, object_parts=pen_scene.obj.parts)


def _make_env(pen_scene, refs, **cfg_kw):
    from dextag.sim.backend import make_backend

    cfg = TrackingEnvConfig(print_spec=False, **cfg_kw)
    be = make_backend("cpu", pen_scene.sim_model, cfg.num_envs, cfg.substeps, object_parts=pen_scene.obj.parts,
                      nthread=1)
    return TrackingEnv(cfg, refs, backend=be, ctrl_range=pen_scene.sim_model.model.actuator_ctrlrange,
                       tactile_sensor=simple_sensor(pen_scene.obj, be.hand_body_names),
                       symmetry_axis=pen_scene.obj.symmetry_axis, pivot=joint1_pivot(pen_scene.sim_model.model))

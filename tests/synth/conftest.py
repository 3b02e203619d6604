"""Small synthetic datasets shared by the synth / qa tests (generated once per session)."""

from __future__ import annotations

import pytest

from dextag.synth.generate import SynthConfig, synthesize_dataset


def make(tmp_path_factory, obj: str, n: int, noise: str, seed: int):
    root = tmp_path_factory.mktemp(f"{obj}_{noise}_{seed}")
    out = root / f"{obj}.h5"
    summary = synthesize_dataset(obj, n, noise, seed, out, root / "raw", SynthConfig(), progress=False)  # CLI defaults
    return out, summary


@pytest.fixture(scope="session")
def clean_pen(tmp_path_factory):
    return make(tmp_path_factory, "pen", 2, "clean", 11)


@pytest.fixture(scope="session")
def clean_hammer(tmp_path_factory):
    return make(tmp_path_factory, "hammer", 2, "clean", 12)


@pytest.fixture(scope="session")
def paper_pen(tmp_path_factory):
    return make(tmp_path_factory, "pen", 1, "paper", 13)

"""Simulated worlds of every packaged scene, built once for all perception tests (~0.5 s each)."""

from __future__ import annotations

import pytest
from marker_views import SCENES

from apvlm.core.scene import load_scene
from apvlm.world.sim.world import SimWorld


@pytest.fixture(scope="package")
def worlds():
    built = {name: SimWorld(load_scene(name), "panda", seed=None) for name in SCENES}
    yield built
    for world in built.values():
        world.close()


@pytest.fixture(scope="package")
def world(worlds):
    return worlds[SCENES[0]]

"""Shared fixtures: simulated worlds are built once per test module (building one takes ~0.5 s);
a loopback OpenAI-compatible server serves one test; compiled models are cached in the session's
temporary folder, not the user's."""

from __future__ import annotations

import os

import pytest

from apvlm.core.scene import load_scene
from apvlm.world.sim.model_cache import CACHE_ENV
from apvlm.world.sim.world import SimWorld
from fake_servers import FakeOpenAI


@pytest.fixture(scope="session", autouse=True)
def model_cache_folder(tmp_path_factory):
    """The model cache of every world (and ``apvlm`` subprocess) of the session: a folder of its own."""
    before = os.environ.get(CACHE_ENV)
    folder = tmp_path_factory.mktemp("model_cache")
    os.environ[CACHE_ENV] = str(folder)
    yield folder
    if before is None:
        os.environ.pop(CACHE_ENV, None)
    else:
        os.environ[CACHE_ENV] = before


@pytest.fixture(scope="module")
def world_factory():
    """Build (and cache) SimWorlds by (scene, robot, seed) for one test module."""
    cache: dict[tuple, SimWorld] = {}

    def make(scene: str, robot: str = "panda", seed: int | None = None) -> SimWorld:
        key = (scene, robot, seed)
        if key not in cache:
            cache[key] = SimWorld(load_scene(scene), robot, seed=seed)
        return cache[key]

    yield make
    for world in cache.values():
        world.close()


@pytest.fixture
def server():
    """A loopback OpenAI-compatible server that knows the model ``local-model`` (script its replies)."""
    s = FakeOpenAI(models={"local-model"})
    yield s
    s.close()


@pytest.fixture
def bench_root(tmp_path, monkeypatch):
    """An empty folder standing in for the packaged benchmark sets (``apvlm/benchsets``): write a
    set into it (:func:`bench_set_files.write_set`) and its scenes load by name."""
    from apvlm.app.jobs import scene_digest
    from apvlm.core import bench_sets

    root = tmp_path / "benchsets"
    root.mkdir()
    monkeypatch.setattr(bench_sets, "packaged_root", lambda: root)
    scene_digest.cache_clear()  # digests are cached by name, and these names are the packaged set's
    yield root
    scene_digest.cache_clear()

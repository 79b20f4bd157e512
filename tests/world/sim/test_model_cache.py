"""Compiled models kept on disk: a world loaded from the cache is a fresh compile of its trial,
array for array, and renders and plans as one; a key that names what the model is read from; a
bad file compiled again; a bounded folder; a cache that can be turned off."""

import os
from pathlib import Path

import mujoco
import numpy as np
import pytest
from test_pool import SIDE_VIEW, differing

from apvlm.core.scene import load_scene
from apvlm.world.sim import model_cache
from apvlm.world.sim.model_cache import CACHE_ENV, cache_folder, cache_key
from apvlm.world.sim.pool import POOL
from apvlm.world.sim.world import SimWorld


def model_files(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.mjb"))


@pytest.mark.slow
@pytest.mark.parametrize(("name", "robot"), [("mug_inclined", "panda"), ("lego_cup_inclined", "ur5e")])
def test_a_world_loaded_from_the_cache_is_a_fresh_world_of_its_trial(name, robot, tmp_path, monkeypatch):
    scene = load_scene(name)
    POOL.clear()
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    SimWorld(scene, robot, seed=3).close()  # compiled, saved
    (saved,) = model_files(tmp_path)
    POOL.clear()  # the next world cannot take the first one's model from the pool
    loaded = SimWorld(scene, robot, seed=5)
    monkeypatch.setenv(CACHE_ENV, "off")
    fresh = SimWorld(scene, robot, seed=5)
    try:
        assert model_files(tmp_path) == [saved]
        assert differing(loaded.model, fresh.model) == []
        assert loaded.built.user_statistics == fresh.built.user_statistics
        assert loaded.built.object_bodies == fresh.built.object_bodies
        assert loaded.built.robot_bodies == fresh.built.robot_bodies
        assert np.array_equal(loaded.q, fresh.q)
        assert np.array_equal(loaded.observe().rgb, fresh.observe().rgb)
        view, other = loaded.render_view(SIDE_VIEW, depth=True), fresh.render_view(SIDE_VIEW, depth=True)
        assert np.array_equal(view.rgb, other.rgb) and np.array_equal(view.depth, other.depth)
        assert loaded.target_pixels(SIDE_VIEW, downscale=8) == fresh.target_pixels(SIDE_VIEW, downscale=8)
        a, b = loaded.plan_camera(loaded.T_base_goal), fresh.plan_camera(fresh.T_base_goal)
        assert a.reason == b.reason and np.array_equal(a.q_path, b.q_path)
    finally:
        loaded.close()
        fresh.close()
        POOL.clear()


@pytest.mark.slow
def test_a_file_that_does_not_load_is_compiled_again_and_replaced(tmp_path, monkeypatch):
    scene = load_scene("tin_upright")
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "models"))
    monkeypatch.chdir(tmp_path)  # MuJoCo logs the truncated file to MUJOCO_LOG.TXT here
    POOL.clear()
    SimWorld(scene, "ur5e", seed=1).close()
    POOL.clear()
    (saved,) = model_files(tmp_path / "models")
    whole = saved.read_bytes()
    saved.write_bytes(whole[: len(whole) // 2])  # cut short
    world = SimWorld(scene, "ur5e", seed=1)
    world.close()
    POOL.clear()
    assert saved.read_bytes() == whole
    assert "Truncated model file" in (tmp_path / "MUJOCO_LOG.TXT").read_text()


def test_the_folder_is_the_variables_or_the_users_cache_or_none():
    assert cache_folder({CACHE_ENV: "/x/models"}) == Path("/x/models")
    assert cache_folder({CACHE_ENV: "off"}) is None
    assert cache_folder({"XDG_CACHE_HOME": "/c"}) == Path("/c/apvlm/models")
    assert cache_folder({}) == Path.home() / ".cache" / "apvlm" / "models"


MESH = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"


def test_the_key_changes_with_the_files_the_model_is_read_from(tmp_path):
    (tmp_path / "meshes").mkdir()
    mesh = tmp_path / "meshes" / "part.obj"
    mesh.write_text(MESH)
    mjcf = tmp_path / "robot.xml"
    mjcf.write_text(
        '<mujoco><compiler meshdir="meshes"/><asset><mesh file="part.obj"/></asset>'
        '<worldbody><body name="link"><geom type="mesh" mesh="part"/></body></worldbody></mujoco>'
    )
    spec = mujoco.MjSpec.from_file(str(mjcf))
    key = cache_key("kind", spec, mjcf)
    assert cache_key("kind", spec, mjcf) == key
    assert cache_key("other kind", spec, mjcf) != key
    os.utime(mesh, ns=(mesh.stat().st_atime_ns, mesh.stat().st_mtime_ns + 1))
    assert cache_key("kind", spec, mjcf) != key


def test_the_folder_keeps_the_models_used_last_within_its_bound(tmp_path):
    files = [tmp_path / f"{k}.mjb" for k in range(4)]
    for age, file in enumerate(files):
        file.write_bytes(b"x" * 100)
        os.utime(file, ns=(0, (10 + age) * 10**9))  # files[3] used last, files[0] first
    (tmp_path / "notes.txt").write_bytes(b"x" * 1000)  # not a model: left
    model_cache._bound(tmp_path, keep=files[0], max_bytes=250)
    assert model_files(tmp_path) == [files[0], files[3]]
    assert (tmp_path / "notes.txt").exists()

"""A process that runs no more episodes closes the worlds it kept for the next one."""

from __future__ import annotations

import pytest

from apvlm.app.worlds import make_world, release_worlds
from apvlm.core.scene import load_scene


@pytest.mark.slow  # builds a world (~1 s)
def test_release_worlds_closes_the_kept_world_so_the_next_one_is_built_afresh():
    scene = load_scene("tin_upright")
    with make_world(scene, "ur5e", seed=0) as first:
        model = first.model
    with make_world(scene, "ur5e", seed=1) as kept:  # what the process kept for it
        assert kept.model is model
    release_worlds()
    with make_world(scene, "ur5e", seed=1) as afresh:
        assert afresh.model is not model
    release_worlds()

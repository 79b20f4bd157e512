"""An episode folder written by the real writer, shared by the records tests of a module."""

from __future__ import annotations

from pathlib import Path

import pytest

from apvlm.app.run import RunOptions, run_one


@pytest.fixture(scope="module")
def episode_dir(tmp_path_factory) -> Path:
    """A 3DD oracle episode on the tilted mug (a few steps, calls, a grid, objects)."""
    out = tmp_path_factory.mktemp("episode")
    run_one(RunOptions(scene="mug_inclined", method="3DD", vlm="oracle", seed=1, out=out))
    return out

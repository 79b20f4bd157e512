"""The frozen set apvlm-bench-v1: 20 scenes per tier, each valid, of its tier, checked on both
robots, its digest in the manifest; and (slow) every scene still passes the checks it passed."""

from __future__ import annotations

import hashlib
from collections import Counter
from importlib import resources
from pathlib import Path

import pytest

from apvlm.app.scene_generator import CHECK_ROBOTS, check_scene, scene_file_name
from apvlm.app.scene_sampler import TIER_KNOBS
from apvlm.core.bench_sets import MANIFEST
from apvlm.core.scene import QUERY_KINDS, load_scene

SET = Path(str(resources.files("apvlm") / "benchsets" / "apvlm-bench-v1"))
PER_TIER = 20


def test_the_set_is_twenty_scenes_per_tier_listed_in_its_manifest_with_their_digests():
    files = sorted(p.name for p in SET.glob("*.toml"))
    assert files == sorted(scene_file_name(t, k) for t in TIER_KNOBS for k in range(1, PER_TIER + 1))
    lines = (SET / MANIFEST).read_text(encoding="utf-8").splitlines()
    assert lines == [f"{hashlib.sha256((SET / f).read_bytes()).hexdigest()}  {f}" for f in files]
    assert "apvlm scenes --generate 20" in (SET / "README.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("tier", list(TIER_KNOBS))
def test_each_scene_is_valid_of_its_tier_checked_on_both_robots_and_the_query_kinds_take_turns(tier):
    kinds = Counter()
    for k in range(1, PER_TIER + 1):
        path = SET / scene_file_name(tier, k)
        scene = load_scene(path)
        assert scene.name == path.stem and scene.tier == tier
        assert scene.query_kind == QUERY_KINDS[(k - 1) % len(QUERY_KINDS)]
        assert (scene.jitter.pos_m, scene.jitter.yaw_deg) == (0, 0)
        assert set(scene.difficulty) == set(CHECK_ROBOTS) and min(scene.difficulty.values()) >= 1
        assert scene.accepts(scene.answers[0])
        kinds[scene.query_kind] += 1
    assert set(kinds.values()) == {PER_TIER // len(QUERY_KINDS)}


@pytest.mark.slow
@pytest.mark.parametrize("name", [Path(scene_file_name(t, k)).stem for t in TIER_KNOBS for k in range(1, PER_TIER + 1)])
def test_every_scene_still_passes_its_checks_in_the_moves_recorded(name):
    """Valid, hard from home, a reachable view showing the target, and the oracle answering in the
    moves recorded, on both robots: all 60 scenes (about 6 s each)."""
    scene = load_scene(SET / f"{name}.toml")
    for robot in CHECK_ROBOTS:
        assert check_scene(scene, robot, home_share=TIER_KNOBS[scene.tier].home_share) == scene.difficulty[robot], robot

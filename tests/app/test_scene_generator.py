"""The scene generator: same seed, same bytes; every candidate a valid scene of its tier and
query kind; the checks refuse a scene they should; a small generation passes its checks."""

from __future__ import annotations

import hashlib
import tomllib

import numpy as np
import pytest

from apvlm.app.scene_generator import CHECK_ROBOTS, GenerationProgress, check_scene, generate_scenes
from apvlm.app.scene_sampler import TIER_KNOBS, sample_scene
from apvlm.core.bench_sets import MANIFEST, write_manifest
from apvlm.core.catalogue import CATALOGUE, LOOK_ALIKES
from apvlm.core.errors import ConfigError
from apvlm.core.grading import colour_named
from apvlm.core.scene import CONTAINER_KINDS, QUERY_KINDS, load_scene, scene_from_dict
from apvlm.core.toml_writer import toml_text


def _sample(tier: str, query_kind: str, seed: int) -> dict:
    return sample_scene(np.random.default_rng(seed), TIER_KNOBS[tier], query_kind=query_kind, name="s", tier=tier)


def test_the_same_seed_gives_the_same_bytes_and_another_seed_another_scene():
    for tier in TIER_KNOBS:
        for kind in QUERY_KINDS:
            assert toml_text(_sample(tier, kind, 7)) == toml_text(_sample(tier, kind, 7))
            assert toml_text(_sample(tier, kind, 7)) != toml_text(_sample(tier, kind, 8))


@pytest.mark.parametrize("tier", list(TIER_KNOBS))
@pytest.mark.parametrize("query_kind", QUERY_KINDS)
def test_every_candidate_is_a_valid_scene_of_its_tier_and_query_kind(tier, query_kind):
    knobs = TIER_KNOBS[tier]
    for seed in range(12):
        data = _sample(tier, query_kind, seed)
        scene = scene_from_dict(tomllib.loads(toml_text(data)))
        assert (scene.tier, scene.query_kind, scene.jitter.pos_m, scene.jitter.yaw_deg) == (tier, query_kind, 0, 0)
        holder = scene.object("holder")
        assert holder.kind in CONTAINER_KINDS and scene.target.inside == "holder"
        tilt = holder.euler_deg[0]
        assert knobs.tilt_deg[0] <= tilt <= knobs.tilt_deg[1] or (
            tilt == 0 and holder.kind in ("cereal_bowl", "lidded_box")
        )
        distance = float(np.hypot(*holder.pos[:2]))
        assert knobs.distance_m[0] - 1e-3 <= distance <= knobs.distance_m[1] + 1e-3
        clutter = [o for o in scene.objects if o.name.startswith("clutter")]
        assert len(clutter) <= knobs.clutter[1]
        if knobs.occluder == 0:
            assert not any(o.name == "occluder" for o in scene.objects)
        if query_kind == "count":
            group = scene.target_group
            assert len(group) >= 2 and scene.answers == (str(len(group)),)
            assert scene.target.kind not in ("eraser", "lego_brick")  # two side by side read as one
            assert scene.query.startswith("How many ")
        elif query_kind == "colour":
            colour = CATALOGUE[scene.target.kind].colour(scene.target.colour)
            assert scene.answers == (colour.name, *colour.also) and colour_named(scene.answers[0]) == colour.name
            assert scene.target.kind not in ("eraser", "aa_battery")  # printed in other colours
        elif query_kind == "which":
            assert sum(o.kind in CONTAINER_KINDS for o in scene.objects) >= 2 and scene.query.startswith("Which ")
            assert scene.accepts(scene.answers[0])
        else:
            assert scene.answers == CATALOGUE[scene.target.kind].answers


def test_the_hard_tier_brings_look_alikes_and_an_occluder():
    decoys = occluders = 0
    for seed in range(20):
        scene = scene_from_dict(_sample("hard", "identity", seed))
        target = scene.target.kind
        decoys += any(o.kind in LOOK_ALIKES.get(target, ()) for o in scene.objects)
        occluders += any(o.name == "occluder" for o in scene.objects)
    assert decoys >= 10 and occluders >= 15


def test_the_manifest_lists_each_scene_file_with_its_digest_sorted(tmp_path):
    (tmp_path / "b.toml").write_text("name = 'b'\n")
    (tmp_path / "a.toml").write_text("name = 'a'\n")
    (tmp_path / "notes.md").write_text("not a scene\n")
    text = write_manifest(tmp_path).read_text()
    digest = {n: hashlib.sha256((tmp_path / n).read_bytes()).hexdigest() for n in ("a.toml", "b.toml")}
    assert text == f"{digest['a.toml']}  a.toml\n{digest['b.toml']}  b.toml\n"


def test_files_already_there_and_bad_arguments_are_refused_before_any_work(tmp_path):
    (tmp_path / "easy-02.toml").write_text("")
    with pytest.raises(ConfigError, match=r"already holds easy-02.toml; give --overwrite"):
        generate_scenes(3, seed=0, tier="easy", out=tmp_path)
    with pytest.raises(ConfigError, match="tier must be one of easy, medium, hard, not 'extreme'"):
        generate_scenes(1, seed=0, tier="extreme", out=tmp_path)
    with pytest.raises(ConfigError, match="at least 1 scene"):
        generate_scenes(0, seed=0, tier="easy", out=tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["easy-02.toml"]


@pytest.mark.slow
def test_a_target_in_plain_view_from_home_is_refused():
    scene = scene_from_dict(
        {
            "name": "open",
            "query": "What is this?",
            "answers": ["box"],
            "objects": [
                {
                    "name": "box",
                    "kind": "box",
                    "pos": [-0.1, 0.3, 0.0],
                    "size": {"x": 0.2, "y": 0.2, "z": 0.05},
                    "target": True,
                }
            ],
            "jitter": {"pos_m": 0.0, "yaw_deg": 0.0},
        }
    )
    assert check_scene(scene, "panda") == "visible from home"


@pytest.mark.slow
def test_a_small_generation_passes_its_checks_and_repeats_to_the_byte(tmp_path):
    reports: list[GenerationProgress] = []
    made = generate_scenes(2, seed=5, tier="medium", out=tmp_path / "a", on_progress=reports.append)
    assert [p.name for p in made.paths] == ["medium-01.toml", "medium-02.toml"]
    assert reports[0].written == 0 and reports[-1].written == 2 and reports[-1].total == 2
    assert sum(made.rejected.values()) == sum(reports[-1].rejected.values()) == len(reports) - 3
    for path, kind in zip(made.paths, QUERY_KINDS, strict=False):
        scene = load_scene(path)
        assert scene.tier == "medium" and scene.query_kind == kind
        assert set(scene.difficulty) == set(CHECK_ROBOTS) and all(n >= 1 for n in scene.difficulty.values())
        assert (
            check_scene(scene, CHECK_ROBOTS[0], home_share=TIER_KNOBS["medium"].home_share)
            == scene.difficulty[CHECK_ROBOTS[0]]
        )
    lines = (tmp_path / "a" / MANIFEST).read_text().splitlines()
    assert lines == [f"{hashlib.sha256(p.read_bytes()).hexdigest()}  {p.name}" for p in made.paths]
    again = generate_scenes(1, seed=5, tier="medium", out=tmp_path / "b")  # a shorter run: the same first scene
    assert again.paths[0].read_bytes() == made.paths[0].read_bytes()

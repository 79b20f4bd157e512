"""Generated scenes: ``apvlm scenes --generate N --seed S --tier T --out DIR``, each checked before it is written.

A scene is sampled from the catalogue (:mod:`apvlm.core.catalogue`): a container (the
*holder*) with the target inside, of a content kind the container is meant for (its ``fits``),
in one of the colours each kind comes in, on a plain, wooden or cloth table, with other objects
about it. What makes a tier hard are its knobs (:data:`TIER_KNOBS`): how far the holder is
tilted and which way its opening faces, how far from the robot it stands, an occluder (a box or
a cylinder) between the robot and it, clutter, look-alike distractors (:data:`LOOK_ALIKES`: a
white ping-pong ball beside the golf ball's mug, or in another container), and how little of
the target the home view may show. The query kinds take turns, scene by scene
(:data:`QUERY_KINDS`, :mod:`apvlm.core.grading` grades each):

- identity, "What is inside the mug?";
- count, "How many marbles are in the tin?": two to four of the target's kind inside the
  holder, as many as fit (:func:`~apvlm.core.scene_rules.packing`); the decoy is one more of
  them outside it;
- colour, "What colour is the object in the cup?": a target of a kind that comes in more than
  one plain colour; the decoy is its kind in another colour;
- which, "Which mug holds the key?": one or two other containers beside the holder, of its kind
  in other colours or of other kinds ("Which container holds the key?"), the decoy a look-alike
  in one of them.

Each candidate is checked on both robots (:data:`CHECK_ROBOTS`) before it is written, as
generated (jitter 0: a frozen benchmark is its scenes as checked):

- from the home view the target (group) is below the identifiability threshold, and below the
  tier's share of it;
- some view the robot can reach shows it above (:func:`~apvlm.episode.reference.best_view`);
- the oracle answers it with ``3Dx``, in an episode run as ``apvlm run`` runs one; its moves on
  each robot are the scene's ``difficulty``.

A candidate that fails is replaced by a new one; :class:`Generation` counts the rejections by
reason. Scene *k* of a tier and seed is drawn from its own random stream (seed, tier, *k*,
attempt), so the same seed writes the same bytes (:mod:`apvlm.core.toml_writer`), and the first
scenes of a longer run are those of a shorter one. The folder's
``MANIFEST.sha256`` (``sha256sum`` format) after each run, over every scene file in the folder.
"""

from __future__ import annotations

import tomllib
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from apvlm.app.run import episode_client
from apvlm.app.scene_sampler import sample_scene, tier_knobs
from apvlm.app.worlds import make_world
from apvlm.core.bench_sets import write_manifest
from apvlm.core.errors import ApvlmError, ConfigError, SceneError
from apvlm.core.files import write_atomic
from apvlm.core.scene import QUERY_KINDS, TIERS, Scene, scene_from_dict
from apvlm.core.toml_writer import toml_text
from apvlm.episode.loop import AgentConfig
from apvlm.episode.reference import best_view
from apvlm.methods.registry import REGISTRY

__all__ = [
    "CHECK_METHOD",
    "CHECK_ROBOTS",
    "MAX_ATTEMPTS",
    "Generation",
    "GenerationError",
    "GenerationProgress",
    "check_scene",
    "generate_scenes",
    "scene_file_name",
]

CHECK_ROBOTS = ("panda", "ur5e")
"""The robots every generated scene is checked on (and has a ``difficulty`` for)."""
CHECK_METHOD = "3Dx"
"""The action space the oracle answers each generated scene with."""
MAX_ATTEMPTS = 200
"""Candidates tried for one scene before the generation gives up."""


class GenerationError(ApvlmError):
    """A tier's knobs gave no scene that passed its checks in :data:`MAX_ATTEMPTS` candidates, or
    a scene file as written would read back as another scene than the one checked."""


@dataclass(frozen=True)
class GenerationProgress:
    """Where a generation stands, reported before the first candidate and after each (the CLI draws it as a bar).

    Attributes:
        written: Scenes written so far.
        total: Scenes to write.
        rejected: Candidates rejected so far, by reason.
    """

    written: int
    total: int
    rejected: dict[str, int]


@dataclass(frozen=True)
class Generation:
    """What :func:`generate_scenes` wrote.

    Attributes:
        paths: The scene files, in order.
        rejected: Candidates rejected, by reason (``visible from home on panda``...).
        manifest: The folder's ``MANIFEST.sha256``.
    """

    paths: tuple[Path, ...]
    rejected: dict[str, int]
    manifest: Path


def scene_file_name(tier: str, number: int) -> str:
    """The file of scene ``number`` (from 1) of ``tier``: ``easy-01.toml``."""
    return f"{tier}-{number:02d}.toml"


def generate_scenes(
    count: int,
    *,
    seed: int,
    tier: str,
    out: Path,
    overwrite: bool = False,
    on_progress: Callable[[GenerationProgress], None] | None = None,
) -> Generation:
    """Generate, check and write ``count`` scenes of ``tier`` into ``out`` (see the module docs),
    then write ``out``'s manifest.

    Args:
        count: Scenes to write (at least 1).
        seed: The generation's seed (a non-negative integer).
        tier: ``easy``, ``medium`` or ``hard``.
        out: The folder (created if need be); the files are ``<tier>-01.toml``...
        overwrite: Replace scene files already there; without it they are refused before any work.
        on_progress: Called before the first candidate and after each one.

    Raises:
        ConfigError: A bad count, seed or tier, or scene files already in ``out`` (without
            ``overwrite``).
        GenerationError: A scene found no candidate passing its checks (or, a bug, its file
            would not read back as the scene checked).
        OSError: A file could not be written.
    """
    tier_knobs(tier)  # a bad tier fails before anything is written
    if count < 1:
        raise ConfigError(f"--generate takes at least 1 scene, got {count}")
    if seed < 0:
        raise ConfigError(f"--seed must be a non-negative integer, got {seed}")
    names = [scene_file_name(tier, k) for k in range(1, count + 1)]
    there = [n for n in names if (out / n).exists()]
    if there and not overwrite:
        more = f" and {len(there) - 1} more" if len(there) > 1 else ""
        raise ConfigError(f"{out} already holds {there[0]}{more}; give --overwrite to replace them")
    out.mkdir(parents=True, exist_ok=True)
    rejected: Counter[str] = Counter()
    paths: list[Path] = []
    if on_progress is not None:
        on_progress(GenerationProgress(0, count, {}))
    for k, name in enumerate(names, start=1):
        for attempt in range(MAX_ATTEMPTS):
            text, reason = _candidate(seed=seed, tier=tier, number=k, attempt=attempt)
            if text is not None:
                paths.append(out / name)
                write_atomic(paths[-1], text.encode("utf-8"))
            else:
                rejected[str(reason)] += 1
            if on_progress is not None:
                on_progress(GenerationProgress(len(paths), count, dict(rejected)))
            if text is not None:
                break
        else:
            raise GenerationError(
                f"scene {k} of tier {tier} (seed {seed}): none of {MAX_ATTEMPTS} candidates passed the checks "
                f"({', '.join(f'{n} {r}' for r, n in rejected.most_common())})"
            )
    return Generation(tuple(paths), dict(rejected), write_manifest(out))


def _candidate(*, seed: int, tier: str, number: int, attempt: int) -> tuple[str | None, str | None]:
    """Candidate ``attempt`` for scene ``number`` of ``tier``: (its file's text, None) when it
    passes the checks, else (None, why not)."""
    knobs = tier_knobs(tier)
    rng = np.random.default_rng([seed, TIERS.index(tier), number, attempt])
    query_kind = QUERY_KINDS[(number - 1) % len(QUERY_KINDS)]
    data = sample_scene(rng, knobs, query_kind=query_kind, name=Path(scene_file_name(tier, number)).stem, tier=tier)
    try:
        scene = scene_from_dict(data, source=str(data["name"]))
    except SceneError:
        return None, "layout refused by the scene checks"
    difficulty = {}
    for robot in CHECK_ROBOTS:
        outcome = check_scene(scene, robot, home_share=knobs.home_share)
        if isinstance(outcome, str):
            return None, f"{outcome} on {robot}"
        difficulty[robot] = outcome
    table = {key: data[key] for key in ("name", "description", "query", "query_kind")}
    table["answers"] = list(scene.answers)  # written out: a frozen scene keeps them if the catalogue changes
    table.update({key: data[key] for key in ("tier", "table")})
    table["difficulty"] = difficulty
    table.update({key: data[key] for key in ("objects", "jitter")})
    comments = (
        f"Generated by apvlm scenes --generate (tier {tier}, seed {seed}, scene {number}, candidate {attempt + 1}).",
        f"Checked on {' and '.join(CHECK_ROBOTS)}: hard from home, a view the robot reaches shows the target,",
        f"and the oracle answers it with {CHECK_METHOD} ({', '.join(f'{r} in {_moves(n)}' for r, n in difficulty.items())}).",
    )
    text = toml_text(table, comments=comments)
    written = scene_from_dict(tomllib.loads(text), source=str(data["name"]))
    if written.model_dump() != {**scene.model_dump(), "difficulty": difficulty}:  # the file is the scene checked
        raise GenerationError(f"{data['name']}: the scene file written reads back as another scene")
    return text, None


def _moves(n: int) -> str:
    return f"{n} move{'' if n == 1 else 's'}"


def check_scene(scene: Scene, robot: str, *, home_share: float = 1.0) -> int | str:
    """Check ``scene`` on ``robot`` as the generator does (see the module docs).

    Args:
        scene: The scene, as it would be written (its jitter 0).
        robot: The robot model.
        home_share: The home view must show less of the target than this share of the
            identifiability threshold.

    Returns:
        The oracle's moves (the scene's difficulty on ``robot``), or why the scene fails:
        ``visible from home``, ``no reachable view shows it``, ``the oracle does not answer it``.
    """
    with make_world(scene, robot) as world:
        if world.target_pixels() >= home_share * world.answerable_pixels:
            return "visible from home"
        view = best_view(world, world)
        if view is None or not view.identifiable:
            return "no reachable view shows it"
        method = REGISTRY.method(CHECK_METHOD)
        client = episode_client("oracle", world, world, method)
        episode = method.run(world, client, AgentConfig(), query=scene.query, truth=world)
        if not episode.success:
            return "the oracle does not answer it"
        return int(episode.metrics["moves"])

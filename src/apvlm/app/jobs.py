"""What a sweep runs: jobs (one episode each), the paper's protocols, and sweep files.

A job is one episode: scene x robot x method x VLM x mode x seed, and the agent settings that
differ from :class:`~apvlm.episode.loop.AgentConfig`'s defaults (``budget``, ``max_iterations``,
any field of it). Its :attr:`Job.key` names its line in ``results.jsonl`` and its episode
folder, so a rerun can tell what is done; settings at their defaults leave the key as it was.

Protocols (the paper's designs, with the VLM the user gives):

- ``table1`` (Exp1, Table I): the ``ur5``, Exp1 Scenes 1 and 2 (``tin_upright``, ``mug_inclined``),
  the eight action spaces, ten trials each: 160 episodes.
- ``exp2`` (Exp2): the Panda, the three Exp2 scenes (``golfball_mug``, ``strawberry_cup``,
  ``lego_cup_inclined``), AP-VLM with 3Dx against TGCSR, five trials each: 30 episodes.

And the benchmark, ours:

- ``bench``: every scene of the benchmark set ``apvlm-bench-v1`` (:mod:`apvlm.core.bench_sets`)
  on the Panda and the UR5e, with 3Dx, one trial each; and the same jobs with the ground-truth
  policies ``oracle`` and ``random`` (the ceiling and the floor the report sets beside the VLM;
  run once when the VLM is one of them).

Every protocol's methods can be replaced (``methods=``, ``apvlm eval --methods``).

Trial ``i`` runs with seed ``base_seed + i``: the scene's jitter and, for models that sample,
the sampling seed.

A sweep file (TOML) spans any grid::

    scenes = ["mug_inclined", "my_scene.toml"]  # or a benchmark set's name: all its scenes
    robots = ["panda", "ur5e"]            # optional (default panda): apvlm.app.worlds.ROBOTS
    methods = ["3Dx", "3DD", "TGCSR"]     # apvlm.methods.registry: action spaces and baselines
    vlms = ["oracle", "openai:gpt-4o"]
    trials = 5
    base_seed = 0                         # optional
    modes = ["two-call"]                  # optional
    llm = "openai:gpt-4o-mini"            # optional: TGCSR's language model (default: the VLM)

    [agent]                               # optional: any AgentConfig field but mode (see modes)
    budget = "verdicts"                   # 10 analyzer verdicts instead of 10 moves
    max_iterations = 10
"""

from __future__ import annotations

import functools
import hashlib
import json
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypedDict

from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator

from apvlm.app.worlds import ROBOTS
from apvlm.core.bench_sets import bench_sets, set_scenes
from apvlm.core.errors import ConfigError, SceneError
from apvlm.core.scene import packaged_scenes, scene_file
from apvlm.core.text import not_utf8
from apvlm.episode.loop import AGENT_MODES, AgentConfig, AgentMode, agent_mode
from apvlm.methods.registry import REGISTRY, Registry

__all__ = [
    "AgentSettings",
    "Job",
    "ProtocolSpec",
    "PROTOCOLS",
    "SweepSpec",
    "agent_settings",
    "protocol_jobs",
    "sweep_jobs",
    "load_sweep_file",
]

AgentSettings = tuple[tuple[str, Any], ...]
"""Agent settings as a job carries them: sorted (field, value) pairs, hashable, defaults left out."""


def agent_settings(settings: dict[str, Any] | AgentSettings | None, *, where: str = "agent settings") -> AgentSettings:
    """``settings`` (AgentConfig field -> value) validated and normalised for a :class:`Job`.

    ``mode`` is a job's own field, so it is refused here; values equal to the defaults are
    dropped, so a job that names them has the key of one that does not.

    Raises:
        ConfigError: One line naming an unknown field, ``mode``, or the first invalid value.
    """
    values = dict(settings or {})
    if not values:
        return ()
    if "mode" in values:
        raise ConfigError(f"{where}: mode is set per job (modes = [...] or --mode), not as an agent setting")
    return tuple(sorted(AgentConfig.from_settings(values, where=where).settings().items()))


@dataclass(frozen=True, order=True)
class Job:
    """One episode of a sweep.

    Attributes:
        scene, robot, method, vlm, seed, mode: What runs.
        llm: TGCSR's language model, when not the VLM itself.
        agent: The agent settings that differ from the defaults (:func:`agent_settings`
            normalises them: a job built with defaults named equals one built without).
    """

    scene: str
    robot: str
    method: str
    vlm: str
    seed: int
    mode: AgentMode = "two-call"
    llm: str | None = None
    agent: AgentSettings = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "agent", agent_settings(self.agent))

    def agent_config(self) -> AgentConfig:
        """The loop settings the job runs with: its mode and agent settings over the defaults."""
        return AgentConfig.from_settings({**dict(self.agent), "mode": self.mode})

    @property
    def key(self) -> str:
        """A stable, file-name-safe id, e.g. ``mug_inclined-1f3a9c2e__ur5e__3Dx__oracle__two-call__s3``.

        The scene part carries a digest of the scene file's content, so an edited scene (or
        another file of the same name) never passes for episodes already run.
        """
        vlm = re.sub(r"[^A-Za-z0-9._-]+", "-", self.vlm).strip("-")
        scene = re.sub(r"[^A-Za-z0-9._-]+", "-", Path(self.scene).stem)
        llm = "" if self.llm is None else "+llm-" + re.sub(r"[^A-Za-z0-9._-]+", "-", self.llm).strip("-")
        key = f"{scene}-{scene_digest(self.scene)}__{self.robot}__{self.method}__{vlm}{llm}__{self.mode}__s{self.seed}"
        return key + (f"__agent-{self.agent_digest}" if self.agent else "")

    @property
    def agent_digest(self) -> str:
        """First 8 hex digits of the sha256 of the agent settings as JSON (keys sorted)."""
        text = json.dumps(dict(self.agent), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:8]

    def as_dict(self) -> dict[str, object]:
        return {
            "scene": self.scene,
            "robot": self.robot,
            "method": self.method,
            "vlm": self.vlm,
            "seed": self.seed,
            "mode": self.mode,
            "llm": self.llm,
            "agent": dict(self.agent),
        }


@functools.lru_cache(maxsize=256)
def scene_digest(scene: str) -> str:
    """First 8 hex digits of the sha256 of a scene's file (packaged name, benchmark scene name or
    path: :func:`apvlm.core.scene.scene_file`); ``missing`` if none.

    Raises:
        SceneError: A benchmark scene its set's manifest refuses (:mod:`apvlm.core.bench_sets`).
    """
    try:
        return hashlib.sha256(scene_file(scene).read_bytes()).hexdigest()[:8]
    except OSError:
        return "missing"


class ProtocolSpec(TypedDict):
    """One protocol: the grid it runs, with the VLM the user gives.

    Attributes:
        robots: The robots.
        scenes: Scene names, or a benchmark set's name standing for all its scenes (:func:`sweep_jobs`).
        methods: The methods by default.
        trials: Trials per cell by default.
        bounds: The ground-truth policies that run the same jobs beside the VLM (the ceiling and
            the floor of a benchmark), none for the paper's protocols.
    """

    robots: list[str]
    scenes: list[str]
    methods: list[str]
    trials: int
    bounds: list[str]


PROTOCOLS: dict[str, ProtocolSpec] = {
    "table1": {
        "robots": ["ur5"],
        "scenes": ["tin_upright", "mug_inclined"],
        "methods": list(REGISTRY.names_of("ap-vlm")),
        "trials": 10,
        "bounds": [],
    },
    "exp2": {
        "robots": ["panda"],
        "scenes": ["golfball_mug", "strawberry_cup", "lego_cup_inclined"],
        "methods": ["3Dx", "TGCSR"],
        "trials": 5,
        "bounds": [],
    },
    "bench": {
        "robots": ["panda", "ur5e"],
        "scenes": ["apvlm-bench-v1"],
        "methods": ["3Dx"],
        "trials": 1,
        "bounds": list(REGISTRY.policy_names),
    },
}


class SweepSpec(BaseModel):
    """A validated sweep file.

    Methods are checked against the registry given as the validation context's ``registry``
    (:func:`load_sweep_file` passes one), :data:`~apvlm.methods.registry.REGISTRY` by default.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    scenes: list[str] = Field(min_length=1)
    robots: list[str] = Field(default_factory=lambda: ["panda"], min_length=1)
    methods: list[str] = Field(min_length=1)
    vlms: list[str] = Field(default_factory=lambda: ["oracle"], min_length=1)
    modes: list[str] = Field(default_factory=lambda: ["two-call"], min_length=1)
    trials: int = Field(default=1, ge=1, le=10000)
    base_seed: int = Field(default=0, ge=0)
    llm: str | None = None
    agent: dict[str, Any] = Field(default_factory=dict)

    @field_validator("agent")
    @classmethod
    def _agent(cls, value: dict[str, Any]) -> dict[str, Any]:
        try:
            return dict(agent_settings(value, where="agent"))
        except ConfigError as error:
            raise ValueError(str(error).removeprefix("agent: ")) from None

    @field_validator("robots", "methods", "modes")
    @classmethod
    def _known(cls, value: list[str], info: ValidationInfo) -> list[str]:
        registry = _registry(info.context)
        allowed: dict[str, list[str]] = {
            "robots": list(ROBOTS),
            "methods": list(registry.names),
            "modes": list(AGENT_MODES),
        }
        field = info.field_name
        if field is None:  # pydantic names the field of every field validator
            raise ValueError("_known validates fields only")
        choices = allowed[field]
        bad = [v for v in value if v not in choices]
        if bad:
            raise ValueError(f"unknown {field[:-1]}(s) {bad}; choose from {choices}")
        return value

    def jobs(self, *, registry: Registry = REGISTRY) -> list[Job]:
        """The sweep's jobs; ``registry`` is the one the file was validated against."""
        return sweep_jobs(
            scenes=self.scenes,
            robots=self.robots,
            methods=self.methods,
            vlms=self.vlms,
            modes=[agent_mode(m) for m in self.modes],
            trials=self.trials,
            base_seed=self.base_seed,
            llm=self.llm,
            agent=self.agent,
            registry=registry,
        )


def _registry(context: object) -> Registry:
    registry = context.get("registry") if isinstance(context, dict) else None
    return registry if registry is not None else REGISTRY


def sweep_jobs(
    *,
    scenes: Sequence[str],
    robots: Sequence[str],
    methods: Sequence[str],
    vlms: Sequence[str],
    trials: int,
    modes: Sequence[AgentMode] = ("two-call",),
    base_seed: int = 0,
    llm: str | None = None,
    agent: dict[str, Any] | AgentSettings | None = None,
    registry: Registry = REGISTRY,
) -> list[Job]:
    """The full grid, in a stable order (scene, robot, method, vlm, mode, trial).

    A scene that names a benchmark set (:func:`apvlm.core.bench_sets.bench_sets`) stands for
    all its scenes, in its order (:func:`~apvlm.core.bench_sets.set_scenes` checks them).
    ``llm`` applies to the jobs of methods that take a language model (TGCSR) only; ``agent``
    (AgentConfig field -> value, :func:`agent_settings`) to every job.
    """
    takes_llm = {m: registry.method(m).takes_llm for m in methods}
    settings = agent_settings(agent)
    sets = bench_sets()
    scenes = [name for s in scenes for name in (set_scenes(s) if s in sets else [s])]
    return [
        Job(
            scene=s,
            robot=r,
            method=m,
            vlm=v,
            seed=base_seed + t,
            mode=mode,
            llm=llm if takes_llm[m] else None,
            agent=settings,
        )
        for s in scenes
        for r in robots
        for m in methods
        for v in vlms
        for mode in modes
        for t in range(trials)
    ]


def protocol_jobs(
    name: str,
    *,
    vlm: str,
    trials: int | None = None,
    base_seed: int = 0,
    llm: str | None = None,
    modes: Sequence[AgentMode] = ("two-call",),
    agent: dict[str, Any] | AgentSettings | None = None,
    methods: Sequence[str] | None = None,
) -> list[Job]:
    """The jobs of a protocol (see the module docs), with ``agent`` settings over the defaults.

    Args:
        name: The protocol (:data:`PROTOCOLS`).
        vlm: The VLM; the protocol's bounds run beside it (once, when it is one of them).
        trials: Trials per cell (default: the protocol's).
        base_seed: The first trial's seed.
        llm: TGCSR's language model, when not the VLM.
        modes: The agent's modes.
        agent: AgentConfig field -> value (:func:`agent_settings`).
        methods: The methods (default: the protocol's).

    Raises:
        ConfigError: An unknown protocol or method.
        SceneError: The protocol's benchmark set is not installed, or its manifest refuses a scene.
    """
    if name not in PROTOCOLS:
        raise ConfigError(f"unknown protocol {name!r}; choose one of {sorted(PROTOCOLS)}")
    p = PROTOCOLS[name]
    sets = bench_sets()
    for scene in p["scenes"]:
        if scene not in sets and scene not in packaged_scenes():  # an installation without the set's files
            raise SceneError(
                f"protocol {name}: no benchmark set {scene!r} is installed (the sets: {sorted(sets) or 'none'})"
            )
    return sweep_jobs(
        scenes=p["scenes"],
        robots=p["robots"],
        methods=p["methods"] if methods is None else methods,
        vlms=list(dict.fromkeys([vlm, *p["bounds"]])),
        trials=trials if trials is not None else p["trials"],
        base_seed=base_seed,
        llm=llm,
        modes=modes,
        agent=agent,
    )


def load_sweep_file(path: str | Path, *, registry: Registry = REGISTRY) -> SweepSpec:
    """Read and validate a sweep file against ``registry``; :class:`ConfigError` naming the field otherwise."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"sweep file {path} does not exist") from None
    except UnicodeDecodeError as error:
        raise ConfigError(f"sweep file {path}: {not_utf8(error)}") from None
    except OSError as error:
        raise ConfigError(f"sweep file {path}: cannot read: {error.strerror}") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"sweep file {path}: invalid TOML: {error}") from None
    try:
        return SweepSpec.model_validate(data, context={"registry": registry})
    except ValidationError as error:
        first = error.errors()[0]
        loc = ".".join(str(p) for p in first["loc"])
        raise ConfigError(f"sweep file {path}: {loc}: {first['msg'].removeprefix('Value error, ')}") from None

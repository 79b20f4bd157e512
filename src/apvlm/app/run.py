"""One episode: what ``apvlm run`` and ``apvlm demo`` run, and what every sweep job runs.

Resolves the method once (:mod:`apvlm.methods.registry`), builds the world for a scene, robot
and seed (:func:`apvlm.app.worlds.make_world`) and the client for a VLM spec (the ground-truth
``oracle`` and ``random`` policies are built by the method, since they read the world), runs the
episode, writes the episode folder (:mod:`apvlm.records.episode`) and returns what it did. It
prints nothing: the caller watches the steps through ``on_step``.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from apvlm.app.worlds import HardwareOptions, make_real_world, make_world, simulator
from apvlm.core.errors import ConfigError
from apvlm.core.memory import map_large_blocks, release_free_memory
from apvlm.core.scene import Scene, load_scene
from apvlm.episode.limits import EpisodeLimits
from apvlm.episode.loop import AgentConfig, Episode, Step
from apvlm.methods.registry import REGISTRY, Method, Registry
from apvlm.records.episode import (
    EPISODE_FILE,
    EpisodeRecord,
    HardwareRecord,
    RunIdentity,
    check_episode_folder,
    write_episode,
)
from apvlm.records.pose import Pose
from apvlm.vlm import VLMClient, make_client
from apvlm.vlm.factory import preload_backend
from apvlm.vlm.usage import PriceTable
from apvlm.world import World
from apvlm.world.ground_truth import GroundTruth
from apvlm.world.real.safety import Confirm

__all__ = ["RunOptions", "EpisodeRun", "client_kwargs", "episode_client", "run_one"]


@dataclass(frozen=True)
class RunOptions:
    """Everything one episode takes; plain values, so that runs can be shipped to worker processes.

    Attributes:
        scene: Packaged scene name or scene file.
        robot: One of :data:`apvlm.app.worlds.ROBOTS`.
        method: A method of :data:`apvlm.methods.registry.REGISTRY` (an action space or a baseline).
        vlm: The VLM spec (``oracle``, ``openai:gpt-4o``, ...).
        seed: The trial's seed (the scene's jitter, the random policy, a model's sampling seed).
        agent: The loop settings (mode, iterations, threshold, re-asks); the method sets the
            action space they run on.
        out: The episode folder.
        overwrite: Replace an episode already in ``out`` (once the new one is complete); without
            it such a folder is refused before anything runs.
        owned_folder: ``out`` is apvlm's own (a sweep's job folder): whatever it holds is
            replaced (:func:`~apvlm.records.episode.check_episode_folder`).
        llm: A separate language model, for a method that takes one (TGCSR).
        client_options: ``base_url``, ``cache``, ``cache_mode``, ``prices``, ``temperature``,
            ``call_deadline_s`` for the clients.
        limits: The episode's wall-clock deadline and the VLM transport failures in a row that
            end it (execution bounds, not agent settings: :mod:`apvlm.episode.limits`).
        hardware: The real arm and camera to run on (None: the simulation); ``robot`` then
            names the arm's twin model.
    """

    scene: str
    robot: str = "panda"
    method: str = "3Dx"
    vlm: str = "oracle"
    seed: int = 0
    agent: AgentConfig = AgentConfig()
    out: Path = Path("runs/episode")
    overwrite: bool = False
    owned_folder: bool = False
    llm: str | None = None
    client_options: tuple[tuple[str, Any], ...] = ()
    limits: EpisodeLimits = EpisodeLimits()
    hardware: HardwareOptions | None = None


@dataclass(frozen=True)
class EpisodeRun:
    """What :func:`run_one` did: the episode, where it is recorded, and what it ran."""

    episode: Episode
    path: Path
    record: EpisodeRecord
    method: Method
    scene: Scene


def client_kwargs(options: dict[str, Any]) -> dict[str, Any]:
    """``make_client`` arguments from the plain options of the command line (cache, prices,
    ``temperature``, which becomes a sampling parameter over the default 0)."""
    from apvlm.vlm import Cache

    kwargs = {k: v for k, v in options.items() if k not in ("cache", "cache_mode", "prices", "temperature")}
    if options.get("temperature") is not None:
        kwargs["params"] = {**(kwargs.get("params") or {}), "temperature": float(options["temperature"])}
    if options.get("cache"):
        kwargs["cache"] = Cache(options["cache"], mode=options.get("cache_mode", "read-write"))
    if options.get("prices"):
        kwargs["prices"] = PriceTable.from_file(options["prices"])
    return kwargs


def episode_client(
    spec: str,
    world: World,
    truth: GroundTruth,
    method: Method,
    *,
    seed: int = 0,
    base_url: str | None = None,
    registry: Registry = REGISTRY,
    **options: Any,
) -> VLMClient:
    """The client for ``spec``: the method's ground-truth backend reading ``truth`` when ``registry``
    names ``spec`` a ground-truth policy, or a real VLM.

    A real VLM gets the trial's seed as its sampling seed (where the provider takes one).
    """
    policy = registry.ground_truth(spec)
    if policy is not None:
        return method.ground_truth_client(policy.name, world, truth, seed=seed)
    kwargs = client_kwargs(options)
    kwargs["params"] = {"seed": seed, **(kwargs.get("params") or {})}
    return make_client(spec, base_url=base_url, **kwargs)


def _clients(
    options: RunOptions, method: Method, world: World, truth: GroundTruth, registry: Registry
) -> tuple[VLMClient, VLMClient | None]:
    """The VLM client (and the method's separate language model, when ``llm`` names one)."""
    extra = dict(options.client_options)
    base_url = extra.pop("base_url", None)

    def build(spec: str) -> VLMClient:
        client = episode_client(
            spec, world, truth, method, seed=options.seed, base_url=base_url, registry=registry, **extra
        )
        if registry.ground_truth(spec) is None:
            client.preflight()
        return client

    client = build(options.vlm)
    llm = build(options.llm) if options.llm and options.llm != options.vlm else None
    return client, llm


def run_one(
    options: RunOptions,
    *,
    on_start: Callable[[Scene], None] | None = None,
    on_step: Callable[[Step], None] | None = None,
    client: VLMClient | None = None,
    registry: Registry = REGISTRY,
    confirm: Confirm | None = None,
) -> EpisodeRun:
    """Run and record one episode of ``options.method``, as ``registry`` knows it.

    Args:
        options: What to run.
        on_start: Called with the scene once the world and the clients are ready (a client's
            preflight passed), just before the first step.
        on_step: Called with each step as it finishes.
        client: A ready VLM client to use instead of building one for ``options.vlm``.
        registry: Where the method and the ground-truth policies are looked up (a copy with a
            method of your own, :meth:`~apvlm.methods.registry.Registry.with_method`).
        confirm: On hardware, asked before each motion (``--confirm``); None moves without asking.

    Raises:
        ConfigError: An unknown method or scene, ``llm`` for a method that takes none, a
            ground-truth policy on a real camera, hardware that cannot be reached, or an
            ``out`` that cannot take the episode (:func:`~apvlm.records.episode.check_episode_folder`).
        RecordError: The episode could not be written (nothing was left in ``out``).
    """
    scene = load_scene(options.scene)
    method = registry.method(options.method)  # the one resolution of the name, before building anything
    if options.llm and not method.takes_llm:
        takers = " ".join(m.name for m in registry if m.takes_llm)
        raise ConfigError(f"--llm is the language model of {takers} only; {method.name} takes none")
    hardware = options.hardware
    if hardware is not None and registry.ground_truth(options.vlm) is not None and hardware.camera != "twin":
        raise ConfigError(
            f"{options.vlm} reads the simulator's ground truth, which a real camera does not have; "
            "run it with --camera twin, or give a real VLM (or human)"
        )
    # before the world and any paid call
    check_episode_folder(options.out, overwrite=options.overwrite, owned=options.owned_folder)
    map_large_blocks()  # an episode's images, freed as it goes, leave the process (about 9 MiB of its peak)
    simulator()  # imported before the SDKs start importing beside it (no two threads importing one module)
    preloading = _preload_clients(options, registry) if client is None else None
    if hardware is None:
        world_cm: Any = make_world(scene, options.robot, seed=options.seed)
    else:
        world_cm = make_real_world(scene, options.robot, hardware, confirm=confirm)
    with world_cm as world:
        release_free_memory()  # the model compile's freed scratch, ~70 MiB of the run's peak otherwise
        # the simulator knows its own scene; on hardware the twin holds the scene file's layout
        truth: GroundTruth = world if hardware is None else world.twin
        llm = None
        if client is None:
            if preloading is not None:
                preloading.join()
            client, llm = _clients(options, method, world, truth, registry)
        if hardware is not None:  # a planned (and, with --confirm, confirmed) motion like any other
            home = world.go_home()
            if not home.ok:
                raise ConfigError(
                    f"the home view is refused from where the arm is ({home.reason}); "
                    "bring the arm nearer the home view, or see the plan with --dry-run"
                )
        if on_start is not None:
            on_start(scene)
        start = time.perf_counter()
        episode = method.run(
            world,
            client,
            options.agent,
            query=scene.query,
            truth=truth,
            llm_client=llm,
            on_step=on_step,
            limits=options.limits,
        )
        episode.method = method.name  # the registry's name is the record's, whatever the runner calls itself
        wall = time.perf_counter() - start
        identity = RunIdentity(
            scene=scene.name,
            robot=options.robot,
            vlm=options.vlm,
            seed=options.seed,
            home=Pose.from_matrix(world.T_base_home),
            goal=Pose.from_matrix(truth.T_base_goal),
            answers=tuple(scene.answers),
            llm=options.llm,
            temperature=_temperature(episode),
            wall_time_s=round(wall, 3),
            hardware=_hardware_record(hardware, world) if hardware is not None else None,
        )
        record = write_episode(
            episode, options.out, run=identity, world=world, overwrite=options.overwrite, owned=options.owned_folder
        )
        close = getattr(client.transport, "close", None)
        if close is not None:
            close()
    return EpisodeRun(episode=episode, path=Path(options.out) / EPISODE_FILE, record=record, method=method, scene=scene)


def _preload_clients(options: RunOptions, registry: Registry) -> threading.Thread | None:
    """Import the SDKs of the VLM (and language model) clients in a thread of their own while the
    world is built (:func:`~apvlm.vlm.factory.preload_backend`): the model's load and the
    renderer's GL context run in C, mostly without the interpreter's lock, so the two take less
    time side by side than one after the other. None when no client has an SDK."""
    specs = [s for s in (options.vlm, options.llm) if s and registry.ground_truth(s) is None]
    if not specs:
        return None

    def preload() -> None:
        for spec in specs:
            with contextlib.suppress(Exception):  # imported again, and reported, when the client is made
                preload_backend(spec)

    thread = threading.Thread(target=preload, name="apvlm-preload-sdk", daemon=True)
    thread.start()
    return thread


def _temperature(episode: Episode) -> float | None:
    """The sampling temperature the episode's VLM calls went with (a replay's: the recorded ones')."""
    for step in episode.steps:
        for call in step.calls:
            value = call.params.get("temperature")
            return None if value is None else float(value)
    return None


def _hardware_record(hardware: HardwareOptions, world: Any) -> HardwareRecord:
    return HardwareRecord(
        arm=hardware.arm,
        camera=hardware.camera,
        handeye=str(hardware.handeye) if hardware.handeye is not None else None,
        speed=hardware.safety.speed,
        dry_run=hardware.safety.dry_run,
        versions=world.arm.versions(),
    )

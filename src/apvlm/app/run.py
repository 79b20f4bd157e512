"""One episode from the command line: ``apvlm run`` and ``apvlm demo``.

Builds the simulated world for a scene, robot and seed, the client for a VLM spec (the
ground-truth ``oracle`` and ``random`` backends are built here, since they read the world), runs
the agent, prints each step as it happens and a one-paragraph summary, and writes the episode
folder (:mod:`apvlm.records.episode`).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from apvlm.episode.actions import action_space, make_grid
from apvlm.episode.loop import AgentConfig, Episode, Step, run_episode
from apvlm.methods.baselines import baseline_client, is_baseline, run_method
from apvlm.core.errors import ConfigError
from apvlm.records.episode import write_episode
from apvlm.records.pose import Pose
from apvlm.core.scene import load_scene
from apvlm.vlm import VLMClient, make_client
from apvlm.vlm.usage import PriceTable
from apvlm.world.sim.world import SimWorld

__all__ = ["RunOptions", "episode_client", "run_one", "GROUND_TRUTH_SPECS"]

GROUND_TRUTH_SPECS = ("oracle", "random")


@dataclass(frozen=True)
class RunOptions:
    """Everything ``apvlm run`` takes; ``client_options`` are plain values (``base_url``, ``cache``,
    ``cache_mode``, ``prices``) so that runs can be shipped to worker processes."""

    scene: str
    robot: str = "panda"
    vlm: str = "oracle"
    seed: int = 0
    agent: AgentConfig = AgentConfig()
    out: Path = Path("runs/episode")
    llm: str | None = None
    client_options: tuple[tuple[str, Any], ...] = ()


def client_kwargs(options: dict[str, Any]) -> dict[str, Any]:
    """``make_client`` arguments from the plain options of the command line (cache, prices)."""
    from apvlm.vlm import Cache

    kwargs = {k: v for k, v in options.items() if k not in ("cache", "cache_mode", "prices")}
    if options.get("cache"):
        kwargs["cache"] = Cache(options["cache"], mode=options.get("cache_mode", "read-write"))
    if options.get("prices"):
        kwargs["prices"] = PriceTable.from_file(options["prices"])
    return kwargs


def episode_client(spec: str, world: SimWorld, config: AgentConfig, *, seed: int = 0,
                   base_url: str | None = None, **options: Any) -> VLMClient:
    """The client for ``spec``: a ground-truth backend bound to ``world``, or a real VLM.

    A real VLM gets the trial's seed as its sampling seed (where the provider takes one).
    """
    if spec in GROUND_TRUTH_SPECS:
        from apvlm.methods.ground_truth import GroundTruthTransport

        space = action_space(config.action_space)
        grid = make_grid(space, world.markers.reference.T_base_marker)
        return GroundTruthTransport(spec, world, space, grid, rng=np.random.default_rng(seed)).client()
    kwargs = client_kwargs(options)
    kwargs["params"] = {"seed": seed, **(kwargs.get("params") or {})}
    return make_client(spec, base_url=base_url, **kwargs)


def _print_step(out: TextIO):
    def show(step: Step) -> None:
        at = np.round(step.T_base_cam[:3, 3], 3).tolist()
        verdict = "no verdict"
        if step.analysis is not None:
            a = step.analysis
            verdict = (f"answerable, '{a.answer}' ({a.confidence:.2f})" if a.answerable
                       else f"not answerable ({a.reasoning[:80]})")
        failed = [f"{c.prompt_name} call {c.outcome}: {c.error}" for c in step.calls if not c.ok]
        print(f"[step {step.index}] camera at {at}: {verdict}", file=out)
        for line in failed:
            print(f"          {line}", file=out)
        for attempt in step.attempts:
            print(f"          -> {attempt}", file=out)
        if step.outcome and step.outcome != "moved":
            print(f"          {step.outcome}", file=out)
        out.flush()
    return show


def summary(episode: Episode, *, scene: str, spec: str) -> str:
    """The one-paragraph summary printed at the end of a run."""
    m = episode.metrics
    verdict = "correct" if episode.success else "wrong" if episode.answer else "no answer"
    cost = f"${m['cost_usd']:.4f}" + (f" (+{m['unpriced_calls']} call(s) of a model not in the price table)"
                                     if m.get("unpriced_calls") else "")
    answer = f"'{episode.answer}'" if episode.answer else "none"
    method = episode.config.action_space
    how = method if is_baseline(method) else f"{method}, {episode.config.mode}"
    return (f"{scene} with {spec} ({how}): answer {answer} "
            f"({verdict}), ended by {episode.termination} after {m['iterations']} iteration(s) and {m['moves']} "
            f"move(s); camera path {m['tlp']:.2f} m, final position error {m['pe']:.2f} m, orientation error "
            f"{m['oe_deg']:.0f} deg, {'came' if m['oracle_hit'] else 'did not come'} within 0.1 m of the goal; "
            f"{m['vlm_calls']} VLM call(s), {m['tokens_in']} tokens in / {m['tokens_out']} out, {cost}.")


def _clients(options: RunOptions, world: SimWorld) -> tuple[VLMClient, VLMClient | None]:
    """The VLM client (and TGCSR's separate language model, when ``--llm`` names one)."""
    method = options.agent.action_space
    extra = dict(options.client_options)
    base_url = extra.pop("base_url", None)
    client = None
    if is_baseline(method):
        client = baseline_client(method, options.vlm, world, seed=options.seed)
    if client is None:
        client = episode_client(options.vlm, world, options.agent, seed=options.seed, base_url=base_url, **extra)
        if options.vlm not in GROUND_TRUTH_SPECS:
            client.preflight()
    llm = None
    if options.llm and options.llm != options.vlm:
        llm = (baseline_client(method, options.llm, world, seed=options.seed) if is_baseline(method) else None) \
            or episode_client(options.llm, world, options.agent, seed=options.seed, base_url=base_url, **extra)
        if options.llm not in GROUND_TRUTH_SPECS:
            llm.preflight()
    return client, llm


def run_one(options: RunOptions, *, out: TextIO = sys.stdout, client: VLMClient | None = None) -> tuple[Episode, Path]:
    """Run and record one episode (AP-VLM or a baseline); returns it and the path of its ``episode.json``."""
    scene = load_scene(options.scene)
    method = options.agent.action_space
    if not is_baseline(method):
        action_space(method)  # fail on a bad name before building anything
    if options.llm and method != "TGCSR":
        raise ConfigError(f"--llm is TGCSR's language model; {method} takes none")
    with SimWorld(scene, options.robot, seed=options.seed) as world:
        llm = None
        if client is None:
            client, llm = _clients(options, world)
        print(f"{scene.name}: {scene.query} (robot {options.robot}, {method}, "
              f"vlm {options.vlm}, seed {options.seed})", file=out)
        start = time.perf_counter()
        if is_baseline(method):
            episode = run_method(method, world, client, options.agent, llm_client=llm, on_step=_print_step(out))
        else:
            episode = run_episode(world, client, options.agent, on_step=_print_step(out))
        wall = time.perf_counter() - start
        meta = {
            "scene": scene.name,
            "robot": options.robot,
            "vlm": options.vlm,
            "seed": options.seed,
            "home": Pose.from_matrix(world.T_base_home),
            "goal": Pose.from_matrix(world.T_base_goal) if world.T_base_goal is not None else None,
            "answers": list(scene.answers),
            "llm": options.llm,
            "wall_time_s": round(wall, 3),
        }
        path = write_episode(episode, options.out, meta=meta, world=world)
        close = getattr(client.transport, "close", None)
        if close is not None:
            close()
    print(summary(episode, scene=scene.name, spec=options.vlm), file=out)
    print(f"record: {path}", file=out)
    return episode, path

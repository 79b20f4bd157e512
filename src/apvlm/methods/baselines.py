"""Baselines that run through the same commands, records and metrics as AP-VLM.

- ``TGCSR`` (:mod:`apvlm.methods.tgcsr`): Kwon et al. 2024, "Toward Grounded Commonsense
  Reasoning", as the paper ran it in Exp2: five fixed cameras, a language model asking a
  vision-language model follow-up questions about chosen views.
- ``NBV`` (:mod:`apvlm.methods.nbv`): a classical information-gain next-best-view planner
  after Breyer et al. 2022 (active_grasp), over a voxel map fused from the wrist camera's depth
  (:mod:`apvlm.methods.voxels`), with the chosen VLM's Perception Analyzer deciding when the
  query is answered.

Each returns an :class:`apvlm.episode.loop.Episode` whose ``config.action_space`` is the method's name,
so :func:`apvlm.records.episode.write_episode` and the sweep treat it like any AP-VLM episode.
:func:`run_method` dispatches by name; :func:`baseline_client` builds the ground-truth client a
method needs for the ``oracle`` and ``random`` specs.

The submodules are imported lazily, so ``import apvlm.methods.baselines`` stays cheap.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from apvlm.core.errors import ConfigError

if TYPE_CHECKING:
    from apvlm.episode.loop import AgentConfig, Episode, Step
    from apvlm.vlm import VLMClient
    from apvlm.world.ground_truth import WorldWithTruth

__all__ = ["BASELINES", "is_baseline", "run_method", "baseline_client",
           "run_tgcsr", "TGCSRConfig", "run_nbv", "NBVConfig"]

BASELINES = ("TGCSR", "NBV")
"""Method names the command line accepts besides the eight action spaces."""

_LAZY = {"run_tgcsr": "tgcsr", "TGCSRConfig": "tgcsr", "run_nbv": "nbv", "NBVConfig": "nbv"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"apvlm.methods.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'apvlm.methods.baselines' has no attribute {name!r}")


def is_baseline(name: str) -> bool:
    """Whether ``name`` names a baseline method rather than an AP-VLM action space."""
    return name in BASELINES


def _check(name: str) -> None:
    if name not in BASELINES:
        raise ConfigError(f"unknown baseline {name!r}; choose one of {' '.join(BASELINES)}")


def baseline_client(name: str, spec: str, world: WorldWithTruth, *, seed: int = 0, nbv_space: str = "3Dx",
                    tgcsr_config: Any = None) -> VLMClient | None:
    """The client a baseline needs for a ground-truth spec; ``None`` for any other spec.

    ``TGCSR`` with ``oracle`` answers its own prompts from the simulator (see
    :class:`apvlm.methods.tgcsr.TGCSRGroundTruth`; ``random`` picks its views at random).
    ``NBV`` only asks the Perception Analyzer, so it takes the ordinary ground-truth backend.

    Args:
        name: ``TGCSR`` or ``NBV``.
        spec: The ``--vlm`` spec.
        world: The episode's world (ground truth reads it).
        seed: Trial seed (the random spec's choices).
        nbv_space: The action space whose candidates NBV scores.
        tgcsr_config: The :class:`TGCSRConfig` of the run (its cameras), default when None.
    """
    _check(name)
    if spec not in ("oracle", "random"):
        return None
    if name == "TGCSR":
        from apvlm.methods.tgcsr import TGCSRConfig, TGCSRGroundTruth

        transport = TGCSRGroundTruth(spec, world, tgcsr_config or TGCSRConfig(), rng=np.random.default_rng(seed))
    else:
        from apvlm.episode.actions import action_space, make_grid
        from apvlm.methods.ground_truth import GroundTruthTransport

        space = action_space(nbv_space)
        transport = GroundTruthTransport(spec, world, world, space=space,
                                         grid=make_grid(space, world.markers.reference.T_base_marker),
                                         rng=np.random.default_rng(seed))
    return transport.client()


def run_method(name: str, world: WorldWithTruth, client: VLMClient, config: AgentConfig, *,
               llm_client: VLMClient | None = None, on_step: Callable[[Step], None] | None = None,
               tgcsr_config: Any = None, nbv_config: Any = None) -> Episode:
    """Run one episode of the baseline ``name`` with the command line's agent configuration.

    ``config.confidence_threshold`` applies to both; ``config.max_iterations`` bounds NBV's
    views. Method-specific settings come from ``tgcsr_config`` / ``nbv_config`` (defaults
    reproduce the paper where it says anything).

    Args:
        name: ``TGCSR`` or ``NBV``.
        world: The episode's world, camera at home.
        client: The VLM (for NBV, its Perception Analyzer).
        config: The run's agent configuration (its ``action_space`` is ignored).
        llm_client: TGCSR's language model; the VLM's client when None.
        on_step: Called with each step as it finishes.
        tgcsr_config: A :class:`TGCSRConfig`, or None for the defaults.
        nbv_config: An :class:`NBVConfig`, or None for the defaults.

    Raises:
        ConfigError: ``name`` is not a baseline.
    """
    import dataclasses

    _check(name)
    if name == "TGCSR":
        from apvlm.methods.tgcsr import TGCSRConfig, run_tgcsr

        cfg = dataclasses.replace(tgcsr_config or TGCSRConfig(), confidence_threshold=config.confidence_threshold)
        return run_tgcsr(world, client, cfg, query=world.scene.query, truth=world, llm_client=llm_client,
                         on_step=on_step)
    from apvlm.methods.nbv import NBVConfig, run_nbv

    cfg = dataclasses.replace(nbv_config or NBVConfig(), confidence_threshold=config.confidence_threshold,
                              max_iterations=config.max_iterations)
    return run_nbv(world, client, cfg, query=world.scene.query, truth=world, on_step=on_step)

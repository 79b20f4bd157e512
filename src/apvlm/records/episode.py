"""Episode folders: what a run leaves behind (DESIGN.md, "Records").

``DIR/episode.json`` (the whole episode: configuration, answer, termination, metrics, and per step
the camera pose, the VLM calls, the proposed and executed actions and their outcomes),
``DIR/calls.jsonl`` (every VLM call record in order; ``replay:DIR`` plays them back), and one
PNG per observation (``step_00_view.png``) and per overlay (``step_00_overlay.png``).
Wall-clock fields (``started_at``, ``latency_s``, ``wall_time_s``) are the only parts that differ
between two runs with the same seed.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from apvlm import __version__
from apvlm.episode.loop import Episode, Step
from apvlm.core.files import write_atomic
from apvlm.core.geometry import matrix_to_quat
from apvlm.vlm import CallLog

__all__ = ["write_episode", "TIMING_FIELDS", "git_revision", "without_timing"]

TIMING_FIELDS = ("started_at", "latency_s", "wall_time_s")


def without_timing(record: Any) -> Any:
    """A record (dict/list tree) without its wall-clock fields and source revision: what two runs
    with the same seed must agree on (a commit landing between them changes only ``git_revision``)."""
    if isinstance(record, dict):
        return {k: without_timing(v) for k, v in record.items() if k not in (*TIMING_FIELDS, "git_revision")}
    if isinstance(record, list):
        return [without_timing(v) for v in record]
    return record


def git_revision() -> str | None:
    """The source tree's git revision, when apvlm runs from a checkout."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                             text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def _pose(T: np.ndarray | None) -> dict[str, list[float]] | None:
    if T is None:
        return None
    return {"position": [round(float(c), 6) for c in T[:3, 3]],
            "quat_wxyz": [round(float(c), 6) for c in matrix_to_quat(T[:3, :3])]}


def _write_png(path: Path, rgb: np.ndarray) -> str:
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return path.name


def _step_json(step: Step, out: Path) -> dict[str, Any]:
    view = _write_png(out / f"step_{step.index:02d}_view.png", step.observation.rgb)
    overlay = _write_png(out / f"step_{step.index:02d}_overlay.png", step.overlay) if step.overlay is not None else None
    return {
        "index": step.index,
        "camera": _pose(step.T_base_cam),
        "view": view,
        "overlay": overlay,
        "overlay_source": step.overlay_source,
        "analysis": step.analysis.model_dump() if step.analysis else None,
        "calls": [
            {k: v for k, v in c.model_dump(mode="json").items() if k not in ("variables",)} for c in step.calls
        ],
        "attempts": step.attempts,
        "action": None if step.action is None else {
            "description": step.action.describe(),
            "vertex": step.action.vertex,
            "grid_coords": list(step.action.grid_coords),
            "position": list(step.action.position_base),
            "rot_x_deg": step.action.rot_x_deg,
            "rot_y_deg": step.action.rot_y_deg,
        },
        "motion": step.motion,
        "outcome": step.outcome,
    }


def write_episode(episode: Episode, out: Path, *, meta: dict[str, Any]) -> Path:
    """Write the episode folder; returns the path of ``episode.json``.

    Args:
        episode: The finished episode.
        out: The folder (created if needed).
        meta: Run identity: scene, robot, vlm, seed, the resolved configuration, timing.
    """
    out.mkdir(parents=True, exist_ok=True)
    # A rerun into the same folder replaces the earlier run's log and images, never mixes with them.
    for stale in [out / "calls.jsonl", *out.glob("step_*_view.png"), *out.glob("step_*_overlay.png")]:
        stale.unlink(missing_ok=True)
    log_path = out / "calls.jsonl"
    log = CallLog(log_path)
    for step in episode.steps:
        for call in step.calls:
            log.append(call)
    record = {
        "apvlm_version": __version__,
        "git_revision": git_revision(),
        **meta,
        "action_space": episode.method,
        "mode": episode.config.mode,
        "config": {
            "max_iterations": episode.config.max_iterations,
            "confidence_threshold": episode.config.confidence_threshold,
            "max_reasks": episode.config.max_reasks,
            "on_refused": episode.config.on_refused,
        },
        "query": episode.query,
        "success": episode.success,
        "answer": episode.answer,
        "confidence": episode.confidence,
        "best_guess": episode.best_guess,
        "termination": episode.termination,
        "metrics": episode.metrics,
        "trajectory": [[round(float(c), 6) for c in p] for p in episode.trajectory],
        "steps": [_step_json(s, out) for s in episode.steps],
    }
    path = out / "episode.json"
    write_atomic(path, json.dumps(record, indent=2) + "\n")
    return path

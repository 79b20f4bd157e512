"""Reading an episode folder for display: ``episode.json`` joined with the prompts of ``calls.jsonl``.

``episode.json`` keeps each call without its prompt variables (they can be long); ``calls.jsonl``
keeps them. The prompt a model was shown is rebuilt from the packaged template and those
variables, the same way the client built it (:func:`apvlm.vlm.schema.reply_format_text` fills
``$reply_format`` from the reply model). When the packaged template has changed since the run
(its sha256 differs from the recorded one) the page says so rather than showing a wrong prompt
as if it were the right one.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from apvlm.viewer.errors import ViewerError

__all__ = ["EpisodeFolder", "PromptText", "load_episode_folder", "rebuild_prompt"]


@dataclass(frozen=True)
class PromptText:
    """A call's prompt as far as it can be rebuilt.

    Attributes:
        text: The prompt text, or ``""`` when it cannot be rebuilt.
        note: Why the text is missing or may differ from what was sent; ``""`` when exact.
    """

    text: str
    note: str = ""


@dataclass
class EpisodeFolder:
    """One episode folder, loaded.

    Attributes:
        path: The folder.
        record: The parsed ``episode.json``.
        prompts: Per step, per call, the rebuilt prompt (same nesting as ``record["steps"]``).
    """

    path: Path
    record: dict[str, Any]
    prompts: list[list[PromptText]] = field(default_factory=list)

    @property
    def steps(self) -> list[dict[str, Any]]:
        """The record's steps."""
        return list(self.record.get("steps") or [])


def _reply_format(prompt_name: str, action_space: str | None) -> str | None:
    """The ``$reply_format`` text the client added, from the reply model of this prompt."""
    try:
        from apvlm.episode.actions import action_space as space_named, make_grid
        from apvlm.episode.loop import reply_models
        from apvlm.perception.marker_layout import default_layout
        from apvlm.vlm.replies import AnalyzerReply
        from apvlm.vlm.schema import reply_format_text

        if prompt_name == "analyzer":
            return reply_format_text(AnalyzerReply)
        if action_space is None or prompt_name not in ("policy", "one_call"):
            return None
        space = space_named(action_space)
        grid = make_grid(space, default_layout().reference.T_base_marker)
        if grid is None:
            return None
        policy, one_call = reply_models(space, grid)
        model = policy if prompt_name == "policy" else one_call
        return reply_format_text(model)
    except Exception:  # noqa: BLE001 - a reply model we cannot rebuild leaves a placeholder, not a crash
        return None


def rebuild_prompt(call: dict[str, Any], *, action_space: str | None = None) -> PromptText:
    """The prompt text of a call record from ``calls.jsonl`` (which holds its ``variables``).

    Args:
        call: A CallRecord as a dict, with ``prompt_name``, ``prompt_hash`` and ``variables``.
        action_space: The episode's action space, to rebuild the policy's reply format.
    """
    from apvlm.vlm.prompt import load_prompt

    name = call.get("prompt_name")
    variables = call.get("variables")
    if not name:
        return PromptText("", "the call record names no prompt")
    if variables is None:
        return PromptText("", "calls.jsonl has no variables for this call")
    try:
        prompt = load_prompt(name)
    except Exception as exc:  # noqa: BLE001 - e.g. a prompt file given on the command line
        return PromptText("", f"prompt {name!r} is not a packaged template ({exc})")
    values = {k: str(v) for k, v in variables.items()}
    if "reply_format" in prompt.variables and "reply_format" not in values:
        values["reply_format"] = _reply_format(name, action_space) or "[reply format: the reply model's JSON schema]"
    try:
        text = prompt.render(values)
    except Exception as exc:  # noqa: BLE001 - a template that changed its variables since the run
        return PromptText("", f"cannot rebuild prompt {name!r}: {exc}")
    recorded = call.get("prompt_hash")
    if recorded and recorded != prompt.sha256:
        return PromptText(text, f"the packaged template {name!r} has changed since this run; this is today's text")
    return PromptText(text)


def _read_calls(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    calls = []
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            calls.append(json.loads(line))
        except json.JSONDecodeError:
            continue  # a torn last line of a killed run; the episode.json still holds the replies
    return calls


def _join_prompts(steps: list[dict[str, Any]], logged: list[dict[str, Any]], action_space: str | None
                  ) -> list[list[PromptText]]:
    # Calls are logged in step order; the request hash confirms the pairing, so a log from a
    # different run (a folder reused by hand) is not shown as this run's prompts.
    by_hash: dict[str, list[dict[str, Any]]] = {}
    for call in logged:
        by_hash.setdefault(call.get("request_hash") or "", []).append(call)
    flat = iter(logged)
    prompts: list[list[PromptText]] = []
    for step in steps:
        row = []
        for call in step.get("calls") or []:
            h = call.get("request_hash") or ""
            match = by_hash.get(h, []).pop(0) if by_hash.get(h) else None
            if match is None and not h:
                match = next(flat, None)
            row.append(rebuild_prompt(match, action_space=action_space) if match is not None
                       else PromptText("", "this call is not in calls.jsonl"))
        prompts.append(row)
    return prompts


def load_episode_folder(path: str | Path) -> EpisodeFolder:
    """Load ``path/episode.json`` and the prompts of ``path/calls.jsonl``.

    Raises:
        ViewerError: The folder has no readable ``episode.json``.
    """
    folder = Path(path)
    file = folder / "episode.json"
    try:
        record = json.loads(file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ViewerError(f"{file} does not exist; pass an episode folder written by `apvlm run --out`") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ViewerError(f"cannot read {file}: {exc}") from None
    if not isinstance(record, dict):
        raise ViewerError(f"{file} does not hold an episode record (a JSON object)")
    steps = list(record.get("steps") or [])
    prompts = _join_prompts(steps, _read_calls(folder / "calls.jsonl"), record.get("action_space"))
    return EpisodeFolder(folder, record, prompts)

"""Reading an episode folder for display: its record, and the prompt of each VLM call.

The record keeps each call's prompt variables and the ``$reply_format`` text each prompt was
given, so the prompt a model was shown is the packaged template rendered with them, as the
client rendered it. When the packaged template has changed since the run (its sha256 differs
from the recorded one) the page says so rather than showing a wrong prompt as if it were the
right one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from apvlm.records.episode import EpisodeRecord, StepRecord, read_episode
from apvlm.records.errors import RecordError, RecordVersionError
from apvlm.viewer.errors import ViewerError
from apvlm.vlm import CallRecord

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
        record: Its ``episode.json``.
        prompts: Per step, per call, the rebuilt prompt (same nesting as ``record.steps``).
    """

    path: Path
    record: EpisodeRecord
    prompts: list[list[PromptText]] = field(default_factory=list)

    @property
    def steps(self) -> tuple[StepRecord, ...]:
        """The record's steps."""
        return self.record.steps


def rebuild_prompt(call: CallRecord, *, reply_formats: dict[str, str]) -> PromptText:
    """The prompt text of a recorded call.

    Args:
        call: The call, with its ``prompt_name``, ``prompt_hash`` and ``variables``.
        reply_formats: Prompt name -> the ``$reply_format`` text the run's client filled in.
    """
    from apvlm.vlm.prompt import load_prompt

    name = call.prompt_name
    try:
        prompt = load_prompt(name)
    except Exception as exc:
        return PromptText("", f"prompt {name!r} is not a packaged template ({exc})")
    values = dict(call.variables)
    if "reply_format" in prompt.variables and "reply_format" not in values:
        values["reply_format"] = reply_formats.get(name, "[reply format: the reply model's JSON schema]")
    try:
        text = prompt.render(values)
    except Exception as exc:
        return PromptText("", f"cannot rebuild prompt {name!r}: {exc}")
    if call.prompt_hash != prompt.sha256:
        return PromptText(text, f"the packaged template {name!r} has changed since this run; this is today's text")
    return PromptText(text)


def load_episode_folder(path: str | Path) -> EpisodeFolder:
    """Load ``path/episode.json`` and rebuild its prompts.

    Raises:
        RecordVersionError: The record was written in another schema version (one line naming both).
        ViewerError: The folder has no readable ``episode.json``.
    """
    folder = Path(path)
    try:
        record = read_episode(folder)
    except RecordVersionError:
        raise
    except RecordError as error:
        raise ViewerError(str(error)) from None
    prompts = [[rebuild_prompt(c, reply_formats=record.reply_formats) for c in step.calls] for step in record.steps]
    return EpisodeFolder(folder, record, prompts)

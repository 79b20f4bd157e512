"""Prompt templates: packaged text files under ``prompts/``, one per role, ``$var`` syntax.

``string.Template`` is used instead of ``str.format`` so JSON braces in a prompt need no
escaping (a literal dollar is ``$$``). Every call records the template's name and the sha256 of
its text, so a result can be traced to the exact prompt. The variable ``$reply_format`` is
reserved: the client fills it with the reply model's schema.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from string import Template

from apvlm.vlm.errors import PromptError

__all__ = ["Prompt", "load_prompt", "prompt_names", "RESERVED_VARIABLES"]

RESERVED_VARIABLES = frozenset({"reply_format"})


@dataclass(frozen=True)
class Prompt:
    """A prompt template.

    Attributes:
        name: Template name, e.g. ``"analyzer"`` (the file stem).
        text: Template text with ``$var`` placeholders.
    """

    name: str
    text: str

    def __post_init__(self) -> None:
        if not Template(self.text).is_valid():
            raise PromptError(f"prompt {self.name!r} has an invalid placeholder; write a literal $ as $$")

    @functools.cached_property
    def sha256(self) -> str:
        """The sha256 (hex) of the template text, as recorded with every call."""
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()

    @functools.cached_property
    def variables(self) -> frozenset[str]:
        """Names of the placeholders in the template."""
        return frozenset(Template(self.text).get_identifiers())

    @classmethod
    def from_file(cls, path: str | Path, *, name: str | None = None) -> Prompt:
        """Load a template from a file (for trying prompts outside the package).

        Args:
            path: A UTF-8 text file.
            name: Name to record; defaults to the file stem.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise PromptError(f"cannot read prompt file {path}: {exc.strerror}") from None
        return cls(name=name or path.stem, text=text)

    def missing(self, variables: Mapping[str, str]) -> list[str]:
        """Return the template's variables not given in ``variables`` (reserved ones excluded)."""
        return sorted(self.variables - RESERVED_VARIABLES - set(variables))

    def render(self, variables: Mapping[str, str]) -> str:
        """Substitute ``variables`` into the template.

        Raises:
            PromptError: If a placeholder has no value.
        """
        missing = self.missing(variables) + sorted(v for v in RESERVED_VARIABLES & self.variables if v not in variables)
        if missing:
            raise PromptError(f"prompt {self.name!r} needs variables: {', '.join(missing)}")
        return Template(self.text).substitute({k: str(v) for k, v in variables.items()})


def _folder():
    # A data folder of apvlm.vlm, not a package of its own: works from wheels and source trees.
    return resources.files("apvlm.vlm") / "prompts"


def prompt_names() -> list[str]:
    """Return the names of the packaged templates."""
    folder = _folder()
    return sorted(p.name.removesuffix(".txt") for p in folder.iterdir() if p.name.endswith(".txt"))


@functools.cache
def load_prompt(name: str) -> Prompt:
    """Return the packaged template ``name`` (``prompts/<name>.txt``).

    Raises:
        PromptError: If there is no such template; the message lists the available ones.
    """
    file = _folder() / f"{name}.txt"
    if not name.isidentifier() or not file.is_file():
        raise PromptError(f"unknown prompt {name!r}; packaged prompts: {', '.join(prompt_names())}")
    return Prompt(name=name, text=file.read_text(encoding="utf-8"))

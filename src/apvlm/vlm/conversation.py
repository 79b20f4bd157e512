"""A provider-neutral conversation: turns of text and images, and the raw reply to one.

Backends translate a :class:`Conversation` into their wire format (OpenAI ``messages`` with
``image_url`` parts, Anthropic ``content`` blocks with base64 ``source``), so the request hash,
the re-ask and the human backend are written once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

from apvlm.vlm.image import Detail, EncodedImage
from apvlm.vlm.retry import Failure

__all__ = ["TextPart", "ImagePart", "Turn", "Conversation", "RawReply", "Transport"]


@dataclass(frozen=True)
class TextPart:
    """A piece of text in a turn."""

    text: str


@dataclass(frozen=True)
class ImagePart:
    """An encoded image in a turn, with OpenAI's detail level."""

    image: EncodedImage
    detail: Detail = "auto"


@dataclass(frozen=True)
class Turn:
    """One message: who says it and its parts, in order."""

    role: Literal["user", "assistant"]
    parts: tuple[TextPart | ImagePart, ...]

    @property
    def text(self) -> str:
        """The text parts joined by blank lines."""
        return "\n\n".join(p.text for p in self.parts if isinstance(p, TextPart))


Conversation = tuple[Turn, ...]


@dataclass
class RawReply:
    """What one successful request returned.

    Attributes:
        text: The reply text (for a forced tool call, its input as JSON), or None.
        refusal: The provider's refusal message when it declined, else None.
        tokens_in: Input tokens billed, when reported.
        tokens_out: Output tokens billed, when reported.
    """

    text: str | None
    refusal: str | None = None
    tokens_in: int | None = None
    tokens_out: int | None = None


class Transport(Protocol):
    """One backend's way of sending a conversation and classifying its failures."""

    backend: str
    model: str
    secrets: tuple[str, ...]
    retries: bool

    def send(
        self,
        conversation: Conversation,
        *,
        schema: dict,
        schema_name: str,
        params: dict,
        timeout_s: float,
    ) -> RawReply:
        """Send one request; raise on any failure (``classify`` maps it to an outcome)."""
        ...

    def classify(self, exc: Exception) -> Failure:
        """Map an exception raised by :meth:`send` to a :class:`Failure`."""
        ...

    def preflight(self, *, timeout_s: float) -> None:
        """Check the model exists and the key works; raise :class:`PreflightError` if not."""
        ...

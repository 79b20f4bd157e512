"""A VLM request: which prompt, its variables, the images, and the reply model expected.

A request is checked when it is built (the template exists, every variable is given, images
have the right shape), so a malformed request fails at once in the caller's code instead of
becoming a failed call deep in a sweep.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import KW_ONLY, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel

from apvlm.vlm.errors import PromptError, RequestError
from apvlm.vlm.image import EncodedImage, ImageEncoding, encode_image, image_sha256
from apvlm.vlm.prompt import RESERVED_VARIABLES, Prompt, load_prompt
from apvlm.vlm.replies import AnalyzerReply

__all__ = ["ImageInput", "Request", "check_params"]


@dataclass(frozen=True, eq=False)
class ImageInput:
    """One image of a request.

    An input may go with many requests (the home view with every policy call of an episode): its
    hash and each encoding are made once, when a request first needs them, so its pixels (or its
    file) must not change once it is made.

    Attributes:
        source: An (H, W, 3) uint8 RGB array, or the path of an encoded image file.
        caption: Text put just before the image (e.g. "Current view with the grid").
    """

    source: np.ndarray | Path
    caption: str = ""
    _sha256: str | None = field(default=None, init=False, repr=False)
    _encodings: dict[ImageEncoding, EncodedImage] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        src = self.source
        if isinstance(src, np.ndarray):
            if src.ndim != 3 or src.shape[2] != 3 or src.dtype != np.uint8 or 0 in src.shape:
                raise RequestError(f"image arrays must be (H, W, 3) uint8 RGB, got {src.shape} {src.dtype}")
        elif isinstance(src, str | os.PathLike):
            path = Path(src)
            if not path.is_file():
                raise RequestError(f"image file not found: {path}")
            object.__setattr__(self, "source", path)
        else:
            raise RequestError(f"an image is an RGB array or a path, not {type(src).__name__}")

    def sha256(self) -> str:
        """The image's hash (:func:`~apvlm.vlm.image.image_sha256`), made on first use.

        Raises:
            OSError: The image file cannot be read.
        """
        if self._sha256 is None:
            object.__setattr__(self, "_sha256", image_sha256(self.source))
        assert self._sha256 is not None
        return self._sha256

    def encoded(self, encoding: ImageEncoding) -> EncodedImage:
        """The image encoded as ``encoding`` says (:func:`~apvlm.vlm.image.encode_image`), made on first use.

        Raises:
            RequestError: The image cannot be read or encoded.
        """
        if encoding not in self._encodings:
            self._encodings[encoding] = encode_image(self.source, encoding)
        return self._encodings[encoding]


ImageLike = ImageInput | np.ndarray | str | os.PathLike | tuple


def check_params(params: Mapping[str, Any] | None) -> dict[str, Any]:
    """Return ``params`` as a plain dict after checking the known sampling parameters.

    Raises:
        RequestError: If a known parameter has a bad value or a value is not JSON-like.
    """
    out = dict(params or {})
    for key, value in out.items():
        if not isinstance(value, str | int | float | bool | type(None)):
            raise RequestError(f"parameter {key!r} must be a number, string or bool")
        if isinstance(value, float) and not math.isfinite(value):
            raise RequestError(f"parameter {key!r} must be finite")
    if "max_tokens" in out and not (isinstance(out["max_tokens"], int) and out["max_tokens"] > 0):
        raise RequestError("max_tokens must be a positive integer")
    if "temperature" in out and not 0 <= float(out["temperature"]) <= 2:
        raise RequestError("temperature must be in [0, 2]")
    return out


@dataclass(frozen=True, eq=False)
class Request:
    """What to ask the model.

    Attributes:
        prompt: A packaged template name (e.g. ``"analyzer"``) or a :class:`Prompt`.
        variables: Values for the template's ``$var`` placeholders.
        images: Images in order; each an RGB array, a path, an ``(image, caption)`` pair or an
            :class:`ImageInput`.
        reply_model: The pydantic model the reply must validate as.
        params: Per-request overrides of the client's sampling parameters (``temperature``,
            ``max_tokens``, ``seed``, ...).
    """

    prompt: str | Prompt
    variables: Mapping[str, str] = field(default_factory=dict)
    images: Sequence[ImageLike] = ()
    _: KW_ONLY
    reply_model: type[BaseModel] = AnalyzerReply
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        template = self.prompt if isinstance(self.prompt, Prompt) else load_prompt(self.prompt)
        object.__setattr__(self, "prompt", template)
        reserved = RESERVED_VARIABLES & set(self.variables)
        if reserved:
            raise PromptError(f"variables {sorted(reserved)} are filled by the client")
        missing = template.missing(self.variables)
        if missing:
            raise PromptError(f"prompt {template.name!r} needs variables: {', '.join(missing)}")
        object.__setattr__(self, "variables", {k: str(v) for k, v in self.variables.items()})
        object.__setattr__(self, "images", tuple(_as_image(i) for i in self.images))
        if not (isinstance(self.reply_model, type) and issubclass(self.reply_model, BaseModel)):
            raise RequestError("reply_model must be a pydantic model class")
        object.__setattr__(self, "params", check_params(self.params))

    @property
    def template(self) -> Prompt:
        """The resolved prompt template."""
        assert isinstance(self.prompt, Prompt)
        return self.prompt

    @property
    def image_inputs(self) -> tuple[ImageInput, ...]:
        """The images, each as the :class:`ImageInput` it was checked into when the request was built."""
        return tuple(_as_image(i) for i in self.images)


def _as_image(item: ImageLike) -> ImageInput:
    if isinstance(item, ImageInput):
        return item
    if isinstance(item, tuple):
        if len(item) != 2 or not isinstance(item[1], str):
            raise RequestError("an image pair is (image, caption)")
        return ImageInput(item[0], item[1])
    if isinstance(item, str | os.PathLike):
        return ImageInput(Path(item))
    return ImageInput(item)

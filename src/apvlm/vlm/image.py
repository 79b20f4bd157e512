"""Image encoding for VLM requests: resize, encode, and hash.

Image tokens dominate the cost of a call (OpenAI bills by 512 px tiles at ``detail="high"``,
Anthropic by pixel count), so the longest side, format and quality are explicit settings. The
hash used in cache keys is taken over the source pixels (or file bytes), not over the encoded
bytes, so it does not change with the encoder library's version; the encoding settings enter
the key separately.
"""

from __future__ import annotations

import base64
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from apvlm.vlm.errors import RequestError

__all__ = ["Detail", "MediaType", "ImageEncoding", "EncodedImage", "encode_image", "image_sha256", "load_rgb"]

Detail = Literal["auto", "low", "high"]
"""OpenAI's image ``detail`` levels."""

MediaType = Literal["image/jpeg", "image/png"]
"""The MIME types images are encoded as."""


@dataclass(frozen=True)
class ImageEncoding:
    """How images are sent to the model.

    Attributes:
        max_side: Longest side after resizing in [px]; images are never enlarged.
        format: ``"jpeg"`` (smaller) or ``"png"`` (lossless).
        quality: JPEG quality, 1..100 (ignored for PNG).
        detail: OpenAI's ``detail`` level (``"low"`` is 85 tokens whatever the size); other
            providers ignore it.
    """

    max_side: int = 1024
    format: Literal["jpeg", "png"] = "jpeg"
    quality: int = 85
    detail: Detail = "auto"

    def __post_init__(self) -> None:
        if self.max_side < 16:
            raise RequestError(f"max_side must be at least 16 px, got {self.max_side}")
        if self.format not in ("jpeg", "png"):
            raise RequestError(f"format must be 'jpeg' or 'png', got {self.format!r}")
        if not 1 <= self.quality <= 100:
            raise RequestError(f"quality must be in 1..100, got {self.quality}")
        if self.detail not in ("auto", "low", "high"):
            raise RequestError(f"detail must be 'auto', 'low' or 'high', got {self.detail!r}")

    @property
    def media_type(self) -> MediaType:
        """The MIME type of encoded images."""
        return "image/jpeg" if self.format == "jpeg" else "image/png"


@dataclass(frozen=True)
class EncodedImage:
    """One encoded image, ready to embed in a request.

    Attributes:
        data: Encoded bytes.
        media_type: ``"image/jpeg"`` or ``"image/png"``.
        width: Width after resizing in [px].
        height: Height after resizing in [px].
    """

    data: bytes
    media_type: MediaType
    width: int
    height: int

    @property
    def base64(self) -> str:
        """The bytes, base64-encoded (ASCII)."""
        return base64.b64encode(self.data).decode("ascii")

    @property
    def data_url(self) -> str:
        """A ``data:`` URL, as OpenAI-compatible servers take it."""
        return f"data:{self.media_type};base64,{self.base64}"


def image_sha256(source: np.ndarray | Path) -> str:
    """Return the sha256 (hex) of an image's pixels (arrays) or of its file bytes (paths)."""
    digest = hashlib.sha256()
    if isinstance(source, np.ndarray):
        digest.update(repr((source.shape, str(source.dtype))).encode())
        digest.update(np.ascontiguousarray(source).data)  # its buffer: the bytes tobytes() would copy
    else:
        digest.update(Path(source).read_bytes())
    return digest.hexdigest()


def load_rgb(path: Path) -> np.ndarray:
    """Decode an image file into an (H, W, 3) uint8 RGB array.

    Raises:
        RequestError: If the file cannot be read or decoded.
    """
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise RequestError(f"cannot read image file {path}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def encode_image(source: np.ndarray | Path, encoding: ImageEncoding) -> EncodedImage:
    """Resize (keeping the aspect ratio) and encode an image.

    Args:
        source: An (H, W, 3) uint8 RGB array, or the path of an encoded image file.
        encoding: The settings.

    Returns:
        The encoded image.

    Raises:
        RequestError: If the image cannot be read or encoded.
    """
    rgb = source if isinstance(source, np.ndarray) else load_rgb(Path(source))
    h, w = rgb.shape[:2]
    scale = encoding.max_side / max(h, w)
    if scale < 1.0:
        w, h = max(1, round(w * scale)), max(1, round(h * scale))
        # INTER_AREA averages source pixels, which keeps thin grid lines and labels legible.
        rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
    bgr = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR)
    if encoding.format == "jpeg":
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, encoding.quality])
    else:
        ok, buf = cv2.imencode(".png", bgr)
    if not ok:
        raise RequestError("image encoding failed")
    return EncodedImage(data=buf.tobytes(), media_type=encoding.media_type, width=w, height=h)

"""The exceptions of the command line's own steps: the user's intrinsics files and images."""

from __future__ import annotations

from apvlm.core.errors import ApvlmError

__all__ = ["IntrinsicsError", "ImageError", "NoMarkerError"]


class IntrinsicsError(ApvlmError):
    """An intrinsics file is missing or invalid; the message names the file and the field."""


class ImageError(ApvlmError):
    """An image cannot be read or written."""


class NoMarkerError(ApvlmError):
    """No marker of the layout was found in the image."""

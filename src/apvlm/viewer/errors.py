"""The viewer's exceptions: pages, videos and rerun recordings that cannot be made."""

from __future__ import annotations

from apvlm.core.errors import ApvlmError

__all__ = ["ViewerError", "VideoError", "RerunExportError"]


class ViewerError(ApvlmError):
    """An episode or sweep folder cannot be shown; the message names the file and what is wrong."""


class VideoError(ApvlmError):
    """A video cannot be written (no imageio, unreadable episode, frames of different sizes)."""


class RerunExportError(ApvlmError):
    """A recording cannot be written (rerun-sdk missing, unreadable episode)."""

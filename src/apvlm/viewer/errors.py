"""The viewer's exceptions."""

from __future__ import annotations

from apvlm.core.errors import ApvlmError

__all__ = ["ViewerError"]


class ViewerError(ApvlmError):
    """An episode or sweep folder cannot be shown; the message names the file and what is wrong."""

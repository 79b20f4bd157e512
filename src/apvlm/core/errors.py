"""The exceptions apvlm raises; the CLI turns each into one line and a non-zero exit code."""

from __future__ import annotations

__all__ = ["ApvlmError", "SceneError", "ModelNotFoundError", "ConfigError"]


class ApvlmError(Exception):
    """Base class of every error apvlm raises on purpose."""


class SceneError(ApvlmError):
    """A scene file or scene name is invalid; the message names the field and the reason."""


class ModelNotFoundError(ApvlmError):
    """A robot model (MJCF) could not be found; the message says where it looked."""


class ConfigError(ApvlmError):
    """A configuration value is invalid (unknown robot, bad camera settings, ...)."""

"""apvlm: AP-VLM, scene exploration by vision-language models, in MuJoCo and on real arms."""

from __future__ import annotations

from functools import cache

from apvlm.core.errors import ApvlmError

__all__ = ["ApvlmError", "__version__"]


def __getattr__(name: str) -> str:
    """``__version__``, read from the installed package's metadata when first asked for (importing
    :mod:`importlib.metadata` takes 40 ms, which every ``apvlm`` command would otherwise pay)."""
    if name == "__version__":
        return _version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@cache
def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("apvlm")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "0.0.0"

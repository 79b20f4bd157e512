"""apvlm: AP-VLM, scene exploration by vision-language models, in MuJoCo and on real arms."""

from importlib.metadata import PackageNotFoundError, version

from apvlm.core.errors import ApvlmError

try:
    __version__ = version("apvlm")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"

__all__ = ["ApvlmError", "__version__"]

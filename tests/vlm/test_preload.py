"""Preloading a client's SDK: the SDK of the spec's provider is imported, and nothing for a
provider without one (in a fresh interpreter, which has imported neither)."""

from __future__ import annotations

import subprocess
import sys

import pytest

SCRIPT = """
import sys
from apvlm.vlm.factory import preload_backend

preload_backend("human")
preload_backend("replay:runs/x")
assert "openai" not in sys.modules and "anthropic" not in sys.modules, "an SDK without a client that needs it"
preload_backend("openai-compatible:local-model")
assert "apvlm.vlm.openai_backend" in sys.modules and "anthropic" not in sys.modules
preload_backend("anthropic:claude")
assert "apvlm.vlm.anthropic_backend" in sys.modules
"""


@pytest.mark.slow
def test_preloading_imports_the_sdk_of_the_specs_provider_only():
    result = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr

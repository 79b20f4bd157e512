"""``apvlm --help`` imports none of the machinery of the commands; a command imports its own."""

import json
import subprocess
import sys

import pytest

HEAVY = ("numpy", "cv2", "pydantic", "mujoco", "openai", "anthropic", "importlib.metadata", "apvlm.app", "apvlm.vlm")


def _modules_after(argv: list[str]) -> tuple[str, set[str]]:
    """What ``apvlm ARGV`` printed and which of :data:`HEAVY` it had imported when it exited."""
    code = (
        "import json, sys\n"
        "from apvlm.cli.main import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]), file=sys.stderr)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return done.stdout, set(json.loads(done.stderr.splitlines()[-1]))


def test_help_and_version_import_no_command_machinery():
    out, modules = _modules_after(["--help"])
    assert "run one episode" in out and "calibrate" in out
    assert modules == set()
    out, modules = _modules_after(["--version"])
    assert out.startswith("apvlm ") and modules == {"importlib.metadata"}


@pytest.mark.slow  # imports what run needs (~1.5 s)
def test_a_command_adds_its_own_arguments_when_chosen():
    out, modules = _modules_after(["run", "--help"])
    assert "--action-space" in out and "--max-vlm-failures" in out and "--arm" in out
    assert {"apvlm.app", "apvlm.vlm"} <= modules
    out, modules = _modules_after(["report", "--help"])
    assert "--reference" in out and "apvlm.app" not in modules


def test_help_imports_no_typing_threading_or_signal_beyond_what_python_starts_with():
    light = ("typing", "threading", "signal", "math")
    started = subprocess.run(
        [sys.executable, "-c", f"import json, sys; print(json.dumps([m for m in {light!r} if m in sys.modules]))"],
        capture_output=True,
        text=True,
        check=True,
    )
    code = (
        "import json, sys\n"
        "from apvlm.cli.main import main\n"
        "try:\n"
        "    main(['--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        f"print(json.dumps([m for m in {light!r} if m in sys.modules]), file=sys.stderr)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert set(json.loads(done.stderr.splitlines()[-1])) <= set(json.loads(started.stdout))

"""The motion planner's results: a refusal always says why."""

import numpy as np
import pytest

from apvlm.core.errors import ApvlmError
from apvlm.world.sim.motion import IKResult


def test_an_ik_result_has_a_reason_exactly_when_it_failed():
    q = np.zeros(9)
    assert IKResult(True, q, 0.0, 0.0).reason is None
    assert IKResult(False, q, 0.1, 0.0, "unreachable").reason == "unreachable"
    with pytest.raises(ApvlmError, match="reason exactly when it failed"):
        IKResult(False, q, 0.1, 0.0)  # plan() would have crashed on reason.replace
    with pytest.raises(ApvlmError, match="reason exactly when it failed"):
        IKResult(True, q, 0.0, 0.0, "collision: table")

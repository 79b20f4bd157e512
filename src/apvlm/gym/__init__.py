"""AP-VLM for people who bring their own policy: the ``apvlm/ActivePerception-v0`` Gymnasium environment.

``import apvlm.gym`` registers it; ``gymnasium.make("apvlm/ActivePerception-v0", scene=...,
robot=..., action_space=...)`` then builds it (see :mod:`apvlm.gym.env`).
"""

import gymnasium

from apvlm.gym.env import ENV_ID, ActivePerceptionEnv

__all__ = ["ENV_ID", "ActivePerceptionEnv"]

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="apvlm.gym.env:ActivePerceptionEnv")

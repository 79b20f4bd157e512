"""Worlds the agent acts in: the MuJoCo simulation (``apvlm.world.sim``) and real arms."""

from apvlm.world.protocol import Motion, Observation, World

__all__ = ["Motion", "Observation", "World"]

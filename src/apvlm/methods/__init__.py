"""The methods an episode can be run with: the AP-VLM action spaces, the baselines and the ground-truth policies."""

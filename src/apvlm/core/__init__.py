"""Shared nouns every layer uses: geometry and frames, errors, atomic files, statistics, the scene file model."""

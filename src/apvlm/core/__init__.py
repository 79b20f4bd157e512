"""Shared nouns every layer uses: geometry and frames, errors, atomic files, freed memory given back, statistics, the scene file model."""

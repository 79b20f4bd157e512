"""The procedural textures: the same image for the same arguments, and no seam where they repeat."""

from __future__ import annotations

import numpy as np
import pytest

from apvlm.world.sim.textures import brushed_metal, cloth, noise, printed_band, wood_grain


def _seam_ratio(image: np.ndarray, axis: int) -> float:
    """The mean grey step across the wrap along ``axis`` over the largest such step inside the image.

    A step is the mean absolute difference between two neighbouring rows (axis 0) or columns
    (axis 1); a woven or printed pattern's own edges are among the inside ones, so a texture
    that repeats without a seam scores at most about 1.
    """
    grey = np.moveaxis(image.astype(float).reshape(image.shape[0], image.shape[1], -1).mean(axis=2), axis, 0)
    inside = np.abs(np.diff(grey, axis=0)).mean(axis=1).max()
    wrap = np.abs(grey[0] - grey[-1]).mean()
    return float(wrap / max(inside, 1e-9))


@pytest.mark.parametrize(
    ("name", "image", "axes"),
    [
        ("noise", noise((256, 256), scale=40.0, seed=3), (0, 1)),
        ("wood", wood_grain(512), (1,)),  # along the grain; across it, the tile's edge is a plank joint
        ("cloth", cloth(256), (0, 1)),
        ("brushed metal", brushed_metal(256), (1,)),  # round a can: u wraps
        ("printed band", printed_band(256, base=(0.9, 0.9, 0.9), ink=(0.8, 0.1, 0.1), band=(0.3, 0.6)), (1,)),
    ],
)
def test_textures_repeat_without_a_seam(name, image, axes):
    for axis in axes:
        assert _seam_ratio(image, axis) < 1.05, f"{name}: a seam along axis {axis}"


def test_wood_grain_joins_its_planks_at_the_tile_edge():
    grey = wood_grain(512).astype(float).mean(axis=2)
    assert grey[0].mean() < 0.7 * grey[1].mean()  # the joint line: the next tile's first plank meets here


def test_textures_are_the_same_for_the_same_arguments():
    assert np.array_equal(wood_grain(128), wood_grain(128))
    assert np.array_equal(cloth(64), cloth(64))

"""Grid specs, vertex ids, labels, bounds and nearest vertex."""

from __future__ import annotations

import numpy as np
import pytest

from apvlm.core.geometry import make_transform, rot_z
from apvlm.perception.errors import GridError
from apvlm.perception.grid import Grid, GridSpec, grid_spec
from apvlm.perception.marker_layout import WORKSPACE_ORIGIN, default_layout

# The paper's anchor: the default layout's reference marker, flat at the workspace origin.
ANCHOR = default_layout().reference.T_base_marker


def test_paper_2d_grid() -> None:
    grid = Grid(grid_spec("2D"), ANCHOR)
    assert grid.shape == (4, 4, 1) and len(grid) == 16
    np.testing.assert_allclose(grid.positions_base[:, 2], 0.1)
    np.testing.assert_allclose(grid.vertex(0, 0).position_base, [-0.3, 0.1, 0.1])
    np.testing.assert_allclose(grid.vertex(3, 3).position_base, [0.3, 0.7, 0.1])
    np.testing.assert_allclose(np.diff(sorted(set(grid.positions_base[:, 0].round(9)))), 0.2)
    assert grid.vertex(2, 1).label == "(2; 1)"


def test_paper_3d_cube() -> None:
    grid = Grid(grid_spec("3D"), ANCHOR)
    assert grid.shape == (4, 4, 4)
    lo, hi = grid.bounds_base()
    np.testing.assert_allclose(lo, WORKSPACE_ORIGIN)
    np.testing.assert_allclose(hi - lo, [0.6, 0.6, 0.3])
    np.testing.assert_allclose(grid.heights_base, [0.0, 0.1, 0.2, 0.3])
    assert grid.vertex(1, 2, 3).label == "(1; 2; 3)"
    # The home camera (-0.1, 0.3) is straight above column (1; 1).
    np.testing.assert_allclose(grid.vertex(1, 1, 3).position_base, [-0.1, 0.3, 0.3])
    no_floor = Grid(grid_spec("3D", include_floor=False), ANCHOR)
    np.testing.assert_allclose(no_floor.heights_base, [0.1, 0.2, 0.3])
    fine = Grid(grid_spec("3D", spacing_xy=0.1), ANCHOR)
    assert fine.shape == (7, 7, 4)


def test_ids_are_stable_and_unique() -> None:
    spec = grid_spec("3D")
    a = Grid(spec, ANCHOR)
    b = Grid(spec, make_transform(rot_z(0.3), [0.1, 0.2, 0.0]))
    assert [v.id for v in a.vertices] == list(range(len(a)))
    assert [v.index for v in a.vertices] == [v.index for v in b.vertices]
    assert len({v.label for v in a.vertices}) == len(a)
    for v in a.vertices:
        assert a.vertex_id(*v.index) == v.id
        assert a.parse_label(v.label) is v


def test_grid_follows_its_anchor() -> None:
    T = make_transform(rot_z(np.pi / 2), [0.5, 0.0, 0.02])
    grid = Grid(grid_spec("3D"), T)
    # Marker x is base y after a quarter turn: vertex (1; 0; 0) lies 0.2 m along base y.
    np.testing.assert_allclose(grid.vertex(1, 0, 0).position_base, [0.5, 0.2, 0.02], atol=1e-12)
    np.testing.assert_allclose(grid.vertex(1, 2, 3).position_marker, [0.2, 0.4, 0.3])
    assert grid.contains(np.array([0.4, 0.3, 0.2]))
    assert not grid.contains(np.array([0.6, 0.3, 0.2]))


def test_contains_and_nearest_vertex() -> None:
    grid = Grid(grid_spec("3D"), ANCHOR)
    assert grid.contains(np.array([0.0, 0.4, 0.15]))
    assert grid.contains(np.array([0.3, 0.7, 0.3]))
    assert not grid.contains(np.array([0.0, 0.4, 0.31]))
    assert not grid.contains(np.array([-0.31, 0.4, 0.1]))
    assert grid.contains(np.array([-0.31, 0.4, 0.1]), margin=0.02)
    assert grid.nearest_vertex(np.array([-0.12, 0.33, 0.26])).index == (1, 1, 3)
    assert grid.nearest_vertex(np.array([5.0, 5.0, 5.0])).index == (3, 3, 3)


def test_edges_join_neighbours() -> None:
    grid = Grid(grid_spec("3D"), ANCHOR)
    edges = grid.edges()
    # 4 levels x (2 directions x 4 lines x 3 segments) + 16 columns x 3 segments.
    assert len(edges) == 4 * 24 + 16 * 3
    lengths = np.linalg.norm(grid.positions_base[edges[:, 0]] - grid.positions_base[edges[:, 1]], axis=1)
    assert set(np.round(lengths, 9)) == {0.1, 0.2}
    assert len(Grid(grid_spec("2D"), ANCHOR).edges()) == 24


@pytest.mark.parametrize("text", ["(1; 2; 3)", "1;2;3", "(1, 2, 3)", " ( 1 ; 2 ; 3 ) "])
def test_parse_label_variants(text: str) -> None:
    assert Grid(grid_spec("3D"), ANCHOR).parse_label(text).index == (1, 2, 3)


@pytest.mark.parametrize("text", ["(1; 2)", "(4; 0; 0)", "(0; 0; 9)", "vertex A", ""])
def test_parse_label_refuses(text: str) -> None:
    with pytest.raises(GridError):
        Grid(grid_spec("3D"), ANCHOR).parse_label(text)


def test_2d_parse_label_without_level() -> None:
    assert Grid(grid_spec("2D"), ANCHOR).parse_label("(3; 0)").index == (3, 0, 0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"kind": "4D"},
        {"kind": "3D", "spacing_xy": 0.0},
        {"kind": "3D", "heights": ()},
        {"kind": "3D", "heights": (0.2, 0.1)},
        {"kind": "2D", "heights": (0.1, 0.2)},
    ],
)
def test_bad_specs(kwargs: dict) -> None:
    with pytest.raises(GridError):
        GridSpec(**kwargs)


def test_unknown_kind() -> None:
    # Action-space names are the action layer's (tests/episode/test_actions.py); NAP has no grid.
    with pytest.raises(GridError, match="NAP"):
        grid_spec("NAP")

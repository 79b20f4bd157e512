"""ArUco markers: the table's marker layout and the marker images.

The layout says where each marker lies in the base frame; the simulator prints these markers on
the table, and the Enhanced Observation detects them to recover the camera pose. A marker's frame
follows OpenCV's ArUco convention: origin at the marker centre, x towards the marker image's
right edge, y towards its top edge, z out of the marker. The default layout has nine 5 cm
markers (DICT_4X4_50, ids 0-8) lying flat on the table with their top edge towards base +y, on a
3 x 3 lattice over the workspace footprint; id 0 lies at the workspace origin (-0.3, 0.1, 0) and
is the grid's reference marker, as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from apvlm.geometry import make_transform

__all__ = ["Marker", "MarkerLayout", "default_layout", "marker_image", "WORKSPACE_ORIGIN"]

# The paper's workspace origin in the base frame [m].
WORKSPACE_ORIGIN = (-0.3, 0.1, 0.0)


@dataclass(frozen=True)
class Marker:
    """One square marker.

    Attributes:
        id: Marker id in the layout's dictionary.
        T_base_marker: (4, 4) marker pose in the base frame, ArUco axes.
    """

    id: int
    T_base_marker: np.ndarray = field(repr=False)

    @property
    def position(self) -> np.ndarray:
        """Marker centre (3,) in [m], base frame."""
        return self.T_base_marker[:3, 3]


@dataclass(frozen=True)
class MarkerLayout:
    """A set of markers of one dictionary and one size.

    Attributes:
        markers: The markers, in id order.
        size: Side length of the black square in [m] (what OpenCV calls the marker length).
        dictionary: Name of an OpenCV predefined dictionary, e.g. ``"DICT_4X4_50"``.
        reference_id: The marker the grid is anchored on.
    """

    markers: tuple[Marker, ...]
    size: float = 0.05
    dictionary: str = "DICT_4X4_50"
    reference_id: int = 0

    def by_id(self, marker_id: int) -> Marker:
        """The marker with this id; KeyError when the layout has none."""
        for marker in self.markers:
            if marker.id == marker_id:
                return marker
        raise KeyError(f"marker id {marker_id} is not in the layout (ids: {[m.id for m in self.markers]})")

    @property
    def reference(self) -> Marker:
        """The grid's reference marker."""
        return self.by_id(self.reference_id)

    def aruco_dictionary(self) -> cv2.aruco.Dictionary:
        """The OpenCV dictionary object."""
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))


def default_layout() -> MarkerLayout:
    """The nine table markers of the simulated set-up (see the module docs)."""
    x0, y0, _ = WORKSPACE_ORIGIN
    positions = [(x0 + 0.3 * i, y0 + 0.3 * j) for j in range(3) for i in range(3)]
    markers = tuple(
        Marker(id=k, T_base_marker=make_transform(np.eye(3), [x, y, 0.0])) for k, (x, y) in enumerate(positions)
    )
    return MarkerLayout(markers=markers)


def marker_image(layout: MarkerLayout, marker_id: int, *, cell_px: int = 16, margin_cells: int = 1) -> np.ndarray:
    """Grayscale image (uint8) of a printed marker: the ArUco pattern on a white card.

    The black square (pattern plus its one-cell black border) spans ``layout.size``; the white
    quiet zone of ``margin_cells`` cells around it is part of the card.
    """
    dictionary = layout.aruco_dictionary()
    cells = dictionary.markerSize + 2
    pattern = cv2.aruco.generateImageMarker(dictionary, marker_id, cells * cell_px, borderBits=1)
    side = (cells + 2 * margin_cells) * cell_px
    card = np.full((side, side), 255, dtype=np.uint8)
    m = margin_cells * cell_px
    card[m : m + pattern.shape[0], m : m + pattern.shape[1]] = pattern
    return card


def card_size(layout: MarkerLayout, *, margin_cells: int = 1) -> float:
    """Side length [m] of the white card a marker is printed on (see :func:`marker_image`)."""
    cells = layout.aruco_dictionary().markerSize + 2
    return layout.size * (cells + 2 * margin_cells) / cells

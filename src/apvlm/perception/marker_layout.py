"""The table's ArUco marker layout: where each marker lies, its printed image, and layout files.

The layout says where each marker lies in the base frame; the simulator prints these markers on
the table, and the Enhanced Observation detects them (:mod:`apvlm.perception.detection`) to
recover the camera pose (:mod:`apvlm.perception.marker_pose`). A marker's frame follows OpenCV's
ArUco convention: origin at the marker centre, x towards the marker image's right edge, y
towards its top edge, z out of the marker. The default layout has nine 5 cm markers
(DICT_4X4_50, ids 0-8) lying flat on the table with their top edge towards base +y, on a 3 x 3
lattice over the workspace footprint; id 0 lies at the workspace origin (-0.3, 0.1, 0) and is
the grid's reference marker, as in the paper. :func:`load_layout` reads a real table's layout
from TOML or JSON.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from apvlm.core.geometry import euler_xyz_to_matrix, make_transform
from apvlm.perception.errors import MarkerLayoutError

__all__ = [
    "WORKSPACE_ORIGIN",
    "Marker",
    "MarkerLayout",
    "default_layout",
    "marker_image",
    "card_size",
    "load_layout",
    "layout_from_dict",
]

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
        """The marker with this id; :class:`MarkerLayoutError` when the layout has none."""
        for marker in self.markers:
            if marker.id == marker_id:
                return marker
        raise MarkerLayoutError(f"marker id {marker_id} is not in the layout (ids: {[m.id for m in self.markers]})")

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


# -- layout files -------------------------------------------------------------------------------


def load_layout(path: str | Path) -> MarkerLayout:
    """Read a marker layout for a real table from a TOML or JSON file.

    The file holds ``dictionary`` (an OpenCV predefined dictionary name, default
    ``"DICT_4X4_50"``), ``size`` (black-square side [m], default 0.05), ``reference_id`` (the grid's
    anchor, default the first marker) and a list ``markers`` of tables with ``id``, ``pos``
    (or ``position``: the marker centre [m] in the base frame) and optional ``euler_deg``
    (extrinsic xyz [deg] of the marker frame, ArUco axes, in the base frame; default flat with
    its top edge towards base +y)::

        dictionary = "DICT_4X4_50"
        size = 0.05
        reference_id = 0
        [[markers]]
        id = 0
        pos = [-0.3, 0.1, 0.0]

    Raises:
        MarkerLayoutError: The file is missing, unparseable, or a field is invalid.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise MarkerLayoutError(f"{path}: cannot read the marker layout ({exc.strerror})") from exc
    try:
        raw = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        kind = "JSON" if path.suffix.lower() == ".json" else "TOML"
        raise MarkerLayoutError(f"{path}: not valid {kind}: {exc}") from exc
    return layout_from_dict(raw, source=str(path))


def layout_from_dict(raw: object, *, source: str = "<layout>") -> MarkerLayout:
    """Validate a parsed layout document (see :func:`load_layout`) into a :class:`MarkerLayout`."""

    def fail(field_name: str, reason: str) -> MarkerLayoutError:
        return MarkerLayoutError(f"{source}: field '{field_name}': {reason}")

    if not isinstance(raw, dict):
        raise MarkerLayoutError(f"{source}: expected a table of fields, got {type(raw).__name__}")
    unknown = set(raw) - {"dictionary", "size", "reference_id", "markers"}
    if unknown:
        raise fail(sorted(unknown)[0], "unknown field (expected dictionary, size, reference_id, markers)")
    dictionary = raw.get("dictionary", "DICT_4X4_50")
    if not isinstance(dictionary, str) or not dictionary.startswith("DICT_") or not hasattr(cv2.aruco, dictionary):
        raise fail("dictionary", f"{dictionary!r} is not an OpenCV predefined dictionary such as 'DICT_4X4_50'")
    size = raw.get("size", 0.05)
    if isinstance(size, bool) or not isinstance(size, (int, float)) or not 0.0 < size < 2.0:
        raise fail("size", f"expected the marker side in metres (0 < size < 2), got {size!r}")
    entries = raw.get("markers")
    if not isinstance(entries, list) or not entries:
        raise fail("markers", "expected a non-empty list of markers with id and pos")
    n_ids = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)).bytesList.shape[0]
    markers: list[Marker] = []
    for k, entry in enumerate(entries):
        where = f"markers[{k}]"
        if not isinstance(entry, dict):
            raise fail(where, "expected a table with id, pos and optional euler_deg")
        extra = set(entry) - {"id", "pos", "position", "euler_deg"}
        if extra:
            raise fail(f"{where}.{sorted(extra)[0]}", "unknown field (expected id, pos, euler_deg)")
        marker_id = entry.get("id")
        if isinstance(marker_id, bool) or not isinstance(marker_id, int) or not 0 <= marker_id < n_ids:
            raise fail(f"{where}.id", f"expected an integer id in [0, {n_ids}) for {dictionary}, got {marker_id!r}")
        if any(m.id == marker_id for m in markers):
            raise fail(f"{where}.id", f"id {marker_id} appears twice")
        if "pos" in entry and "position" in entry:
            raise fail(f"{where}.pos", "give pos or position, not both")
        pos = _vector3(entry.get("pos", entry.get("position")), fail, f"{where}.pos")
        euler = _vector3(entry.get("euler_deg", [0.0, 0.0, 0.0]), fail, f"{where}.euler_deg")
        R = euler_xyz_to_matrix(np.deg2rad(euler))
        markers.append(Marker(id=marker_id, T_base_marker=make_transform(R, pos)))
    markers.sort(key=lambda m: m.id)
    reference_id = raw.get("reference_id", entries[0]["id"])
    if not any(m.id == reference_id for m in markers):
        raise fail("reference_id", f"{reference_id!r} is not one of the marker ids {[m.id for m in markers]}")
    return MarkerLayout(markers=tuple(markers), size=float(size), dictionary=dictionary, reference_id=reference_id)


def _vector3(value: object, fail: Callable[[str, str], MarkerLayoutError], field_name: str) -> np.ndarray:
    finite = (
        isinstance(value, (list, tuple))
        and len(value) == 3
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in value)
    )
    if not finite:
        raise fail(field_name, f"expected three finite numbers, got {value!r}")
    return np.asarray(value, dtype=float)

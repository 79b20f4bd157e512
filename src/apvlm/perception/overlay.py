"""Enhanced Observation: the ArUco-anchored grid projected and annotated on a camera image.

The paper writes the grid's base-frame vertices as ``V^B = T^B_C T^C_M V^M``: the camera pose
``T^B_C`` from the robot's kinematics and the reference marker's pose ``T^C_M`` from the image.
Drawing needs the inverse direction, base -> camera, and the two sources disagree on a real
robot by the hand-eye calibration error. What aligns the grid with the *image* is the pose the
image itself shows, so the grid is projected with ``T_cam_base`` estimated from the markers
(:func:`apvlm.perception.markers.estimate_camera_pose`, all visible markers fused). The kinematics serves
three purposes:

- a prior that rejects marker estimates inconsistent with where the arm is (a single
  fronto-parallel marker's mirrored IPPE pose, a misdetection);
- the fallback when no marker is usable. The last marker estimate is carried along by the arm's
  motion. The hand-eye error rides with the camera, so the correction
  ``T_camtrue_camkin = T_cam_base_est(then) @ T_base_cam_kin(then)`` is constant, and now
  ``T_cam_base = T_camtrue_camkin @ inv(T_base_cam_kin(now))``. In simulation the correction
  is the identity up to the marker estimate's error;
- with no marker estimate ever made, the kinematics alone (``inv(T_base_cam)``).

Without kinematics (a user's photograph) a marker-less image keeps the last estimate, assuming
the camera did not move, or gets no grid at all. Every :class:`EnhancedObservation` says which
source was used (:data:`PoseSource`) and why.

Projection reports vertices behind the camera and outside the image instead of clamping them;
grid lines are clipped against the near plane in 3D and against the image rectangle in 2D, and
are drawn as polylines when the lens has distortion.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np

from apvlm.perception.camera import Intrinsics
from apvlm.core.errors import ApvlmError
from apvlm.core.geometry import invert_transform
from apvlm.perception.grid import Grid, GridSpec
from apvlm.perception.markers import (
    CameraPoseEstimate,
    MarkerDetection,
    MarkerLayout,
    detect_markers,
    estimate_camera_pose,
    make_detector,
)

__all__ = [
    "OverlayError",
    "PoseSource",
    "GridProjection",
    "OverlayStyle",
    "EnhancedObservation",
    "EnhancedObserver",
    "project_grid",
    "draw_grid",
]

class OverlayError(ApvlmError, ValueError):
    """An image does not fit the overlay (wrong shape or type, or size unlike the intrinsics)."""


PoseSource = Literal["markers", "fallback", "kinematics", "none"]

# Points closer than this to the camera plane are cut off before projecting [m].
_NEAR_M = 0.01


@dataclass(frozen=True)
class GridProjection:
    """Where each grid vertex falls in one image.

    Attributes:
        ids: (N,) vertex ids, in id order.
        uv: (N, 2) pixel coordinates [px] (with distortion); NaN for vertices behind the camera
            or outside the lens model's valid field. Never clamped to the image border.
        depth: (N,) distance along the optical axis [m]; negative behind the camera.
        in_front: (N,) vertices in front of the camera.
        in_image: (N,) vertices in front and inside the image.
    """

    ids: np.ndarray
    uv: np.ndarray
    depth: np.ndarray
    in_front: np.ndarray
    in_image: np.ndarray

    @property
    def visible_ids(self) -> tuple[int, ...]:
        """Vertices inside the image."""
        return tuple(int(i) for i in self.ids[self.in_image])

    @property
    def behind_ids(self) -> tuple[int, ...]:
        """Vertices behind the camera."""
        return tuple(int(i) for i in self.ids[~self.in_front])

    @property
    def off_image_ids(self) -> tuple[int, ...]:
        """Vertices in front of the camera but outside the image."""
        return tuple(int(i) for i in self.ids[self.in_front & ~self.in_image])


@dataclass(frozen=True)
class OverlayStyle:
    """How the overlay looks. Sizes are for a 480 px high image and scale with the image.

    Attributes:
        level_colors: RGB colour of each level, lowest first (cycled when there are more).
        plane_color: RGB colour of a single-level (2D) grid.
        outline_color: RGB colour of line and text outlines (the contrasting halo).
        line_px: Grid line width [px].
        dot_px: Vertex dot radius [px].
        font_scale: OpenCV Hershey font scale.
        label_alpha: Opacity of the label boxes.
        legend: Whether labelled 3D overlays get a legend of the level colours.
    """

    level_colors: tuple[tuple[int, int, int], ...] = (
        (255, 235, 59),
        (0, 229, 255),
        (118, 255, 3),
        (255, 90, 255),
        (255, 160, 0),
    )
    plane_color: tuple[int, int, int] = (0, 229, 255)
    outline_color: tuple[int, int, int] = (20, 20, 20)
    line_px: float = 1.0
    dot_px: float = 3.0
    font_scale: float = 0.42
    label_alpha: float = 0.7
    legend: bool = True


@dataclass(frozen=True)
class EnhancedObservation:
    """The annotated image õ_t and what went into it.

    Attributes:
        image: (H, W, 3) uint8 RGB overlay.
        source: Which pose drew the grid: ``"markers"`` (this image's markers), ``"fallback"``
            (the last marker estimate, carried by the kinematics when known), ``"kinematics"``
            (forward kinematics alone) or ``"none"`` (no grid drawn).
        note: One line on why that source was used.
        T_cam_base: (4, 4) pose used for the grid, or None with source ``"none"``.
        grid: The grid drawn.
        projection: Per-vertex projection data, or None with source ``"none"``.
        label_boxes: Vertex id -> (x0, y0, x1, y1) pixel box of its drawn label.
        detections: The markers found in the image.
        marker_estimate: The fused marker pose, when the markers gave one.
        camera_uv: (2,) pixel where the current camera position's footprint was drawn, or None.
    """

    image: np.ndarray = field(repr=False)
    source: PoseSource
    note: str
    T_cam_base: np.ndarray | None = field(repr=False)
    grid: Grid = field(repr=False)
    projection: GridProjection | None = field(repr=False)
    label_boxes: dict[int, tuple[int, int, int, int]] = field(repr=False)
    detections: tuple[MarkerDetection, ...] = field(repr=False)
    marker_estimate: CameraPoseEstimate | None = field(repr=False)
    camera_uv: np.ndarray | None = field(default=None, repr=False)


# -- projection ---------------------------------------------------------------------------------


def _valid_normalized_box(intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray] | None:
    """Box of normalised image coordinates (x/z, y/z) where the lens model is trusted.

    Polynomial distortion models fold back far outside the calibrated field, so a point far off
    the image can land inside it. Without distortion every direction is valid (None).
    """
    if not np.any(intrinsics.distortion):
        return None
    w, h = intrinsics.width, intrinsics.height
    border = np.array(
        [[0, 0], [w / 2, 0], [w, 0], [w, h / 2], [w, h], [w / 2, h], [0, h], [0, h / 2]], dtype=np.float64
    )
    xy = cv2.undistortPoints(border.reshape(-1, 1, 2), intrinsics.K, intrinsics.distortion).reshape(-1, 2)
    half = 0.6 * (xy.max(axis=0) - xy.min(axis=0))
    centre = 0.5 * (xy.max(axis=0) + xy.min(axis=0))
    return centre - half, centre + half


def _project_cam(points_cam: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(N, 2) pixels of camera-frame points (N, 3), all in front; NaN outside the lens's valid field."""
    xy = points_cam[:, :2] / points_cam[:, 2:3]
    box = _valid_normalized_box(intrinsics)
    if box is None:
        return np.column_stack([intrinsics.fx * xy[:, 0] + intrinsics.cx, intrinsics.fy * xy[:, 1] + intrinsics.cy])
    uv = np.full((len(xy), 2), np.nan)
    ok = np.all((xy >= box[0]) & (xy <= box[1]), axis=1)
    if np.any(ok):
        projected, _ = cv2.projectPoints(points_cam[ok], np.zeros(3), np.zeros(3), intrinsics.K, intrinsics.distortion)
        uv[ok] = projected.reshape(-1, 2)
    return uv


def project_grid(grid: Grid, T_cam_base: np.ndarray, intrinsics: Intrinsics) -> GridProjection:
    """Project every vertex of a grid into the image.

    Args:
        grid: The grid (vertices in the base frame).
        T_cam_base: (4, 4) base frame in the camera frame (OpenCV axes).
        intrinsics: The camera's intrinsics, distortion included.
    """
    p_cam = grid.positions_base @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]
    in_front = p_cam[:, 2] > _NEAR_M
    uv = np.full((len(p_cam), 2), np.nan)
    uv[in_front] = _project_cam(p_cam[in_front], intrinsics)
    with np.errstate(invalid="ignore"):
        in_image = (
            in_front
            & (uv[:, 0] >= -0.5)
            & (uv[:, 0] <= intrinsics.width - 0.5)
            & (uv[:, 1] >= -0.5)
            & (uv[:, 1] <= intrinsics.height - 0.5)
        )
    return GridProjection(
        ids=np.arange(len(grid)), uv=uv, depth=p_cam[:, 2].copy(), in_front=in_front, in_image=in_image
    )


def _clip_segment_near(a: np.ndarray, b: np.ndarray, near: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The part of the camera-frame segment a-b with z >= near, or None."""
    if a[2] < near and b[2] < near:
        return None
    if a[2] < near:
        a = a + (b - a) * (near - a[2]) / (b[2] - a[2])
    elif b[2] < near:
        b = b + (a - b) * (near - b[2]) / (a[2] - b[2])
    return a, b


def _clip_segment_rect(
    p: np.ndarray, q: np.ndarray, lo: tuple[float, float], hi: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray] | None:
    """Liang-Barsky clipping of the 2D segment p-q to the box [lo, hi], in float (no int overflow)."""
    d = q - p
    t0, t1 = 0.0, 1.0
    for axis in range(2):
        for num, den in ((p[axis] - lo[axis], -d[axis]), (hi[axis] - p[axis], d[axis])):
            if den == 0.0:
                if num < 0.0:
                    return None
                continue
            t = num / den
            if den < 0.0:
                t0 = max(t0, t)
            else:
                t1 = min(t1, t)
            if t0 > t1:
                return None
    return p + t0 * d, p + t1 * d


def _segments_px(
    a_cam: np.ndarray, b_cam: np.ndarray, intrinsics: Intrinsics, *, pieces: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pixel segments of one camera-frame line, clipped to the near plane and the image."""
    clipped = _clip_segment_near(a_cam, b_cam, _NEAR_M)
    if clipped is None:
        return []
    a, b = clipped
    points = a + np.linspace(0.0, 1.0, pieces + 1)[:, None] * (b - a)
    uv = _project_cam(points, intrinsics)
    lo, hi = (-0.5, -0.5), (intrinsics.width - 0.5, intrinsics.height - 0.5)
    out = []
    for p, q in zip(uv[:-1], uv[1:]):
        if np.isnan(p).any() or np.isnan(q).any():
            continue
        segment = _clip_segment_rect(p, q, lo, hi)
        if segment is not None:
            out.append(segment)
    return out


# -- drawing ------------------------------------------------------------------------------------

_SHIFT = 4  # sub-pixel bits for cv2 drawing
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _fixed(p: np.ndarray) -> tuple[int, int]:
    return int(round(p[0] * (1 << _SHIFT))), int(round(p[1] * (1 << _SHIFT)))


def _level_color(style: OverlayStyle, grid: Grid, level: int) -> tuple[int, int, int]:
    if grid.shape[2] == 1:
        return style.plane_color
    return style.level_colors[level % len(style.level_colors)]


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> int:
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return max(w, 0) * max(h, 0)


def _place_label(
    uv: np.ndarray,
    size: tuple[int, int],
    gap: int,
    taken: list[tuple[int, int, int, int]],
    image_wh: tuple[int, int],
) -> tuple[int, int, int, int]:
    """Box (x0, y0, x1, y1) for a label of ``size`` next to ``uv``: the free side, else the least crowded."""
    w, h = size
    u, v = int(round(uv[0])), int(round(uv[1]))
    candidates = []
    # Nearest ring first (diagonals, then sides), then the same ring pushed out: vertices that
    # project onto one pixel (a column seen from straight above) fan their labels out around it.
    for far in (0, h + gap // 2, 2 * h + gap):
        candidates += [
            (u + gap, v - gap - h - far),  # above right
            (u + gap, v + gap + far),  # below right
            (u - gap - w, v - gap - h - far),  # above left
            (u - gap - w, v + gap + far),  # below left
            (u + gap + far // 2, v - h // 2),  # right
            (u - gap - w - far // 2, v - h // 2),  # left
        ]
    best, best_cost = None, None
    for k, (x0, y0) in enumerate(candidates):
        box = (x0, y0, x0 + w, y0 + h)
        outside = (max(0, -x0) + max(0, box[2] - image_wh[0])) * h + (max(0, -y0) + max(0, box[3] - image_wh[1])) * w
        cost = (sum(_overlap(box, t) for t in taken) + 2 * outside, k)
        if best_cost is None or cost < best_cost:
            best, best_cost = box, cost
    return best


def _put_text(image: np.ndarray, text: str, org: tuple[int, int], scale: float, thickness: int, color) -> None:
    cv2.putText(image, text, org, _FONT, scale, color, thickness, cv2.LINE_AA)


def draw_grid(
    image: np.ndarray,
    grid: Grid,
    projection: GridProjection,
    T_cam_base: np.ndarray,
    intrinsics: Intrinsics,
    *,
    labels: bool = True,
    style: OverlayStyle = OverlayStyle(),
    camera_position_base: np.ndarray | None = None,
    visited_vertex_ids: Iterable[int] = (),
) -> tuple[np.ndarray, dict[int, tuple[int, int, int, int]], np.ndarray | None]:
    """Draw grid lines, vertices, labels, legend and markings on a copy of an image.

    Args:
        image: (H, W, 3) uint8 RGB image.
        grid: The grid.
        projection: Its projection (:func:`project_grid`) with the same ``T_cam_base``.
        T_cam_base: (4, 4) base frame in the camera frame.
        intrinsics: The camera's intrinsics.
        labels: Draw the "(x; y)" labels and the legend; off gives the paper's 2DNA overlay.
        style: Colours and sizes.
        camera_position_base: (3,) current camera position [m, base]; its footprint on the
            grid's floor (straight below it) is marked with a crosshair.
        visited_vertex_ids: Vertices already visited, ringed in white.

    Returns:
        ``(overlay, label_boxes, camera_uv)``: the RGB overlay, the box of each drawn label,
        and the pixel of the camera footprint (None when not drawn).
    """
    out = np.ascontiguousarray(image.copy())
    h_img, w_img = out.shape[:2]
    s = min(w_img, h_img) / 480.0  # everything scales with the image
    line_t = max(1, int(round(style.line_px * s)))
    halo_t = line_t + max(1, int(round(s)))
    dot_r = max(2, int(round(style.dot_px * s)))
    font_scale = style.font_scale * s
    text_t = max(1, int(round(s)))
    outline = style.outline_color
    nx, ny, nz = grid.shape
    pieces = 16 if np.any(intrinsics.distortion) else 1

    # Lines, far level first so that near ones stay on top; verticals in each level's colour
    # below it. Each line gets a dark halo so it reads on light and dark backgrounds alike.
    p_cam = grid.positions_base @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]
    edges = grid.edges()
    level_of = np.array([v.index[2] for v in grid.vertices])
    order = np.argsort([-np.mean(p_cam[e, 2]) for e in edges], kind="stable")
    segments = []
    for k in order:
        a, b = edges[k]
        color = _level_color(style, grid, int(min(level_of[a], level_of[b])))
        vertical = level_of[a] != level_of[b]
        for p, q in _segments_px(p_cam[a], p_cam[b], intrinsics, pieces=pieces):
            segments.append((p, q, color, vertical))
    for p, q, _, vertical in segments:
        cv2.line(out, _fixed(p), _fixed(q), outline, halo_t if not vertical else halo_t - 1, cv2.LINE_AA, _SHIFT)
    for p, q, color, vertical in segments:
        cv2.line(out, _fixed(p), _fixed(q), color, line_t if not vertical else max(1, line_t - 1), cv2.LINE_AA, _SHIFT)

    visible = [int(i) for i in projection.ids[projection.in_image]]
    visible.sort(key=lambda i: -projection.depth[i])
    visited = set(int(i) for i in visited_vertex_ids)
    for i in visible:
        centre = _fixed(projection.uv[i])
        color = _level_color(style, grid, grid.vertices[i].index[2])
        if i in visited:
            ring = dot_r + max(3, int(round(3 * s)))
            cv2.circle(out, centre, ring << _SHIFT, outline, halo_t + 2, cv2.LINE_AA, _SHIFT)
            cv2.circle(out, centre, ring << _SHIFT, (255, 255, 255), max(1, line_t + 1), cv2.LINE_AA, _SHIFT)
        cv2.circle(out, centre, dot_r << _SHIFT, color, -1, cv2.LINE_AA, _SHIFT)
        cv2.circle(out, centre, dot_r << _SHIFT, outline, 1, cv2.LINE_AA, _SHIFT)

    camera_uv = None
    if camera_position_base is not None:
        camera_uv = _draw_camera(out, grid, camera_position_base, T_cam_base, intrinsics, s=s, style=style)

    label_boxes: dict[int, tuple[int, int, int, int]] = {}
    if labels:
        taken: list[tuple[int, int, int, int]] = []
        if style.legend and nz > 1:
            taken.append(_draw_legend(out, grid, style, s=s, visited=bool(visited), camera=camera_uv is not None))
        # Other vertices' dots are obstacles too: a label must not hide a vertex.
        dots = {
            i: tuple(int(c) for c in (*(projection.uv[i] - dot_r - 1), *(projection.uv[i] + dot_r + 2)))
            for i in visible
        }
        pad = max(1, int(round(2 * s)))
        gap = dot_r + max(1, int(round(s)))
        layer = out.copy()
        texts = []
        # Nearest first: near vertices are the most spread out and the likeliest picks.
        for i in sorted(visible, key=lambda i: projection.depth[i]):
            vertex = grid.vertices[i]
            (tw, th), base = cv2.getTextSize(vertex.label, _FONT, font_scale, text_t)
            obstacles = taken + [d for j, d in dots.items() if j != i]
            box = _place_label(projection.uv[i], (tw + 2 * pad, th + base + 2 * pad), gap, obstacles, (w_img, h_img))
            taken.append(box)
            label_boxes[i] = box
            cv2.rectangle(layer, box[:2], (box[2] - 1, box[3] - 1), outline, -1)
            texts.append((vertex.label, (box[0] + pad, box[3] - pad - base), box, _level_color(style, grid, vertex.index[2])))
        # Dark, semi-opaque boxes: the level-coloured text reads on any scene, and the scene
        # stays faintly visible beneath.
        out = cv2.addWeighted(layer, style.label_alpha, out, 1.0 - style.label_alpha, 0.0)
        for text, org, box, color in texts:
            cv2.rectangle(out, box[:2], (box[2] - 1, box[3] - 1), color, 1)
            _put_text(out, text, org, font_scale, text_t, color)
    return out, label_boxes, camera_uv


def _draw_camera(
    out: np.ndarray,
    grid: Grid,
    camera_position_base: np.ndarray,
    T_cam_base: np.ndarray,
    intrinsics: Intrinsics,
    *,
    s: float,
    style: OverlayStyle,
) -> np.ndarray | None:
    """Crosshair at the camera's footprint on the grid floor; the camera itself is never in its image."""
    p = np.asarray(camera_position_base, dtype=float).reshape(3).copy()
    p[2] = float(grid.heights_base[0])
    p_cam = T_cam_base[:3, :3] @ p + T_cam_base[:3, 3]
    if p_cam[2] <= _NEAR_M:
        return None
    uv = _project_cam(p_cam[None], intrinsics)[0]
    if np.isnan(uv).any() or not (0 <= uv[0] < intrinsics.width and 0 <= uv[1] < intrinsics.height):
        return None
    r = max(6, int(round(8 * s)))
    t = max(1, int(round(1.5 * s)))
    for color, thick in ((style.outline_color, t + 2), ((255, 255, 255), t)):
        cv2.circle(out, _fixed(uv), r << _SHIFT, color, thick, cv2.LINE_AA, _SHIFT)
        for d in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            a = uv + np.array(d) * (r * 0.4)
            b = uv + np.array(d) * (r * 1.6)
            cv2.line(out, _fixed(a), _fixed(b), color, thick, cv2.LINE_AA, _SHIFT)
    return uv


def _draw_legend(
    out: np.ndarray, grid: Grid, style: OverlayStyle, *, s: float, visited: bool, camera: bool
) -> tuple[int, int, int, int]:
    """Level colours with their heights in the top-left corner; returns the panel's box."""
    font_scale = style.font_scale * s
    text_t = max(1, int(round(s)))
    pad = max(2, int(round(4 * s)))
    rows = [(f"z={k}: {h:.1f} m", _level_color(style, grid, k)) for k, h in enumerate(grid.heights_base)]
    rows = rows[::-1]  # highest level on top, as in the world
    if visited:
        rows.append(("o visited", (255, 255, 255)))
    if camera:
        rows.append(("+ camera", (255, 255, 255)))
    sizes = [cv2.getTextSize(text, _FONT, font_scale, text_t) for text, _ in rows]
    line_h = max(th + base for (_, th), base in sizes) + pad
    width = max(tw for (tw, _), _ in sizes) + 3 * pad + line_h
    height = line_h * len(rows) + pad
    x0, y0 = pad, pad
    roi = out[y0 : y0 + height, x0 : x0 + width]
    roi[:] = (0.35 * roi).astype(np.uint8)  # darkened panel: light text reads on any scene
    for k, ((text, color), ((_, th), base)) in enumerate(zip(rows, sizes)):
        top = y0 + pad + k * line_h
        sw = line_h - pad
        cv2.rectangle(out, (x0 + pad, top), (x0 + pad + sw, top + sw), color, -1)
        _put_text(out, text, (x0 + 2 * pad + sw, top + sw - max(0, (sw - th) // 2)), font_scale, text_t, color)
    return x0, y0, x0 + width, y0 + height


# -- the stateful observer ----------------------------------------------------------------------


class EnhancedObserver:
    """Turns camera images into Enhanced Observations, remembering the last marker estimate.

    Args:
        layout: The markers on the table (base-frame poses); the grid is anchored on
            ``layout.reference``.
        grid: The grid spec (or a ready grid) to draw.
        style: Drawing style.
        prior_tolerance_m: How far [m] a marker estimate of the camera position may lie from the
            kinematic prediction before it is rejected.
        prior_tolerance_deg: The same for the camera orientation [deg].
        kinematics_sigma: (position [m], orientation [deg]) accuracy of the kinematic camera
            pose (hand-eye calibration). Marker fits are weighed against it, so that one
            small marker cannot tilt the grid; several markers outweigh it. None trusts the
            markers alone.
    """

    def __init__(
        self,
        layout: MarkerLayout,
        grid: GridSpec | Grid,
        *,
        style: OverlayStyle = OverlayStyle(),
        prior_tolerance_m: float = 0.10,
        prior_tolerance_deg: float = 15.0,
        kinematics_sigma: tuple[float, float] | None = (0.01, 1.0),
    ) -> None:
        self.layout = layout
        self.grid = grid if isinstance(grid, Grid) else Grid(grid, layout.reference.T_base_marker)
        self.style = style
        self.prior_tolerance_m = prior_tolerance_m
        self.prior_tolerance_deg = prior_tolerance_deg
        self.kinematics_sigma = kinematics_sigma
        self._detector = make_detector(layout)
        self._last_T_cam_base: np.ndarray | None = None
        self._last_T_base_cam_kin: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the last marker estimate (a new episode)."""
        self._last_T_cam_base = None
        self._last_T_base_cam_kin = None

    def _predict(self, T_base_cam: np.ndarray | None) -> tuple[np.ndarray | None, PoseSource, str]:
        """Pose without this image's markers: the carried-over estimate, the kinematics, or nothing."""
        if self._last_T_cam_base is not None and T_base_cam is not None and self._last_T_base_cam_kin is not None:
            # The hand-eye correction T_camtrue_camkin is constant, so carry it to the new pose.
            correction = self._last_T_cam_base @ self._last_T_base_cam_kin
            return correction @ invert_transform(T_base_cam), "fallback", "last marker estimate moved with the kinematics"
        if T_base_cam is not None:
            return invert_transform(T_base_cam), "kinematics", "forward kinematics (no earlier marker estimate)"
        if self._last_T_cam_base is not None:
            return self._last_T_cam_base, "fallback", "last marker estimate; no kinematics, camera assumed unmoved"
        return None, "none", "no marker estimate and no kinematics: grid not drawn"

    def observe(
        self,
        rgb: np.ndarray,
        intrinsics: Intrinsics,
        T_base_cam: np.ndarray | None = None,
        *,
        labels: bool = True,
        camera_position_base: np.ndarray | None = None,
        visited_vertex_ids: Sequence[int] = (),
    ) -> EnhancedObservation:
        """Detect markers, choose the camera pose, project and draw the grid.

        Args:
            rgb: (H, W, 3) uint8 RGB camera image.
            intrinsics: The camera's intrinsics (with distortion for real cameras).
            T_base_cam: (4, 4) camera pose from the forward kinematics, OpenCV axes; None for
                an image without a robot.
            labels: Draw labels and legend (off: the paper's 2DNA overlay).
            camera_position_base: (3,) current camera position [m, base] to mark, or None.
            visited_vertex_ids: Grid vertex ids to mark as visited.
        """
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise OverlayError(f"expected an (H, W, 3) uint8 RGB image, got {rgb.shape} {rgb.dtype}")
        if rgb.shape[:2] != (intrinsics.height, intrinsics.width):
            raise OverlayError(
                f"image is {rgb.shape[1]}x{rgb.shape[0]} px but the intrinsics are for "
                f"{intrinsics.width}x{intrinsics.height} px"
            )
        T_base_cam = None if T_base_cam is None else np.asarray(T_base_cam, dtype=float)
        predicted, source, note = self._predict(T_base_cam)
        detections = detect_markers(rgb, self.layout, intrinsics, detector=self._detector)
        estimate = estimate_camera_pose(
            detections,
            self.layout,
            intrinsics,
            # Only a kinematics-backed prediction is a trustworthy prior; a stale photo pose is not.
            prior_T_cam_base=predicted if T_base_cam is not None else None,
            prior_tolerance_m=self.prior_tolerance_m,
            prior_tolerance_deg=self.prior_tolerance_deg,
            prior_sigma=self.kinematics_sigma,
        )
        if estimate is not None:
            T_cam_base, source = estimate.T_cam_base, "markers"
            note = f"markers {list(estimate.inlier_ids)} fused, {estimate.rms_px:.2f} px rms"
            if estimate.outlier_ids:
                note += f", rejected {list(estimate.outlier_ids)}"
            self._last_T_cam_base, self._last_T_base_cam_kin = T_cam_base, T_base_cam
        else:
            T_cam_base = predicted
            if detections:
                note = f"markers {[d.id for d in detections]} inconsistent with the kinematics; {note}"
            else:
                note = f"no marker visible; {note}"
        if T_cam_base is None:
            return EnhancedObservation(
                image=rgb.copy(),
                source="none",
                note=note,
                T_cam_base=None,
                grid=self.grid,
                projection=None,
                label_boxes={},
                detections=tuple(detections),
                marker_estimate=None,
            )
        projection = project_grid(self.grid, T_cam_base, intrinsics)
        image, label_boxes, camera_uv = draw_grid(
            rgb,
            self.grid,
            projection,
            T_cam_base,
            intrinsics,
            labels=labels,
            style=self.style,
            camera_position_base=camera_position_base,
            visited_vertex_ids=visited_vertex_ids,
        )
        return EnhancedObservation(
            image=image,
            source=source,
            note=note,
            T_cam_base=T_cam_base,
            grid=self.grid,
            projection=projection,
            label_boxes=label_boxes,
            detections=tuple(detections),
            marker_estimate=estimate,
            camera_uv=camera_uv,
        )

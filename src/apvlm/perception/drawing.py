"""Drawing the Enhanced Observation: grid lines, vertex dots, "(x; y)" labels, legend, markings.

Lines get a dark halo and labels sit in dark, semi-opaque boxes so that both read on any scene.
Labels are placed beside their vertex on the least crowded side, never over another vertex's
dot. Every size is for a 480 px high image and scales with the image.

A 3D grid's levels are marked by default (``levels=True``): each label carries its level,
``"(x; y; z)"``, each level has its own colour, and a legend gives the colours' heights. The
paper annotates the cube's vertices "along the x and y axes in the format (x; y)" only, and
such a label names a whole column of four vertices: a VLM reading "(1; 2)" must judge the level
from perspective alone, yet 3DD asks it to name one vertex, and its reply "(1; 2; 2)" would
repeat nothing it can read in the image. So apvlm marks the level by default; ``levels=False``
draws the paper's overlay, ``"(x; y)"`` labels in one colour for all levels, as an ablation
(``apvlm run --labels xy``; the policy's text then says how to count the level).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from apvlm.perception.camera import Intrinsics
from apvlm.perception.grid import Grid
from apvlm.perception.projection import NEAR_M, GridProjection, line_segments_px, project_camera_points

__all__ = ["OverlayStyle", "draw_grid"]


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


_SHIFT = 4  # sub-pixel bits for cv2 drawing
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _fixed(p: np.ndarray) -> tuple[int, int]:
    return int(round(p[0] * (1 << _SHIFT))), int(round(p[1] * (1 << _SHIFT)))


def _fixed_all(points: np.ndarray) -> list[tuple[int, int]]:
    """:func:`_fixed` of each of (N, 2) points: ``np.rint`` rounds half to even, as ``round`` does."""
    return [(int(x), int(y)) for x, y in np.rint(points * (1 << _SHIFT)).astype(np.int64)]


def _level_color(style: OverlayStyle, grid: Grid, level: int, *, levels: bool = True) -> tuple[int, int, int]:
    if grid.shape[2] == 1 or not levels:
        return style.plane_color
    return style.level_colors[level % len(style.level_colors)]


def _place_label(
    uv: np.ndarray,
    size: tuple[int, int],
    gap: int,
    taken: np.ndarray,
    image_wh: tuple[int, int],
) -> tuple[int, int, int, int]:
    """Box (x0, y0, x1, y1) for a label of ``size`` next to ``uv``: the free side, else the least crowded.

    ``taken`` is (M, 4): the boxes (x0, y0, x1, y1) it should not cover. A candidate box scores
    its area of overlap with them summed, plus twice its area outside the image; the lowest
    score wins, and of equal ones the earliest candidate.
    """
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
    x0, y0 = np.array(candidates, dtype=np.int64).T
    x1, y1 = x0 + w, y0 + h
    t = np.asarray(taken, dtype=np.int64).reshape(-1, 4)
    ow = np.minimum(x1[:, None], t[:, 2]) - np.maximum(x0[:, None], t[:, 0])
    oh = np.minimum(y1[:, None], t[:, 3]) - np.maximum(y0[:, None], t[:, 1])
    overlap = (np.maximum(ow, 0) * np.maximum(oh, 0)).sum(axis=1)
    outside = (np.maximum(0, -x0) + np.maximum(0, x1 - image_wh[0])) * h + (
        np.maximum(0, -y0) + np.maximum(0, y1 - image_wh[1])
    ) * w
    k = int(np.argmin(overlap + 2 * outside))  # the first of equal scores: the nearer candidate
    return int(x0[k]), int(y0[k]), int(x1[k]), int(y1[k])


def _dot_boxes(uv: np.ndarray, radius: int) -> np.ndarray:
    """(N, 4) boxes (x0, y0, x1, y1) [px] around vertex dots of ``radius`` at (N, 2) ``uv``, with a
    pixel to spare (truncated towards zero, as ``int`` does)."""
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    return np.concatenate([uv - radius - 1, uv + radius + 2], axis=1).astype(np.int64)


def _put_text(
    image: np.ndarray, text: str, org: tuple[int, int], scale: float, thickness: int, color: tuple[int, int, int]
) -> None:
    cv2.putText(image, text, org, _FONT, scale, color, thickness, cv2.LINE_AA)


def draw_grid(
    image: np.ndarray,
    grid: Grid,
    projection: GridProjection,
    T_cam_base: np.ndarray,
    intrinsics: Intrinsics,
    *,
    labels: bool = True,
    levels: bool = True,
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
        levels: Mark a 3D grid's levels: ``"(x; y; z)"`` labels, a colour per level and its
            legend (see the module docs); off draws the paper's ``"(x; y)"`` in one colour.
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
    _nx, _ny, nz = grid.shape
    pieces = 16 if np.any(intrinsics.distortion) else 1

    # Lines, far level first so that near ones stay on top; verticals in each level's colour
    # below it. Each line gets a dark halo so it reads on light and dark backgrounds alike.
    p_cam = grid.positions_base @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]
    edges = grid.edges()
    level_of = np.array([v.index[2] for v in grid.vertices])
    level_color = [_level_color(style, grid, k, levels=levels) for k in range(nz)]
    order = np.argsort(-p_cam[edges, 2].mean(axis=1), kind="stable")
    edges = edges[order]
    line, p, q = line_segments_px(p_cam[edges[:, 0]], p_cam[edges[:, 1]], intrinsics, pieces=pieces)
    low = np.minimum(level_of[edges[:, 0]], level_of[edges[:, 1]])[line]
    vertical = (level_of[edges[:, 0]] != level_of[edges[:, 1]])[line]
    segments = list(zip(_fixed_all(p), _fixed_all(q), low.tolist(), vertical.tolist()))
    for a, b, _, up in segments:
        cv2.line(out, a, b, outline, halo_t if not up else halo_t - 1, cv2.LINE_AA, _SHIFT)
    for a, b, k, up in segments:
        cv2.line(out, a, b, level_color[k], line_t if not up else max(1, line_t - 1), cv2.LINE_AA, _SHIFT)

    visible = [int(i) for i in projection.ids[projection.in_image]]
    visible.sort(key=lambda i: -projection.depth[i])
    visited = set(int(i) for i in visited_vertex_ids)
    for i, centre in zip(visible, _fixed_all(projection.uv[visible].reshape(-1, 2))):
        color = level_color[level_of[i]]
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
        if style.legend and nz > 1 and levels:
            taken.append(_draw_legend(out, grid, style, s=s, visited=bool(visited), camera=camera_uv is not None))
        # Nearest first: near vertices are the most spread out and the likeliest picks.
        nearest_first = sorted(visible, key=lambda i: projection.depth[i])
        # Other vertices' dots are obstacles too: a label must not hide a vertex.
        dots = _dot_boxes(projection.uv[nearest_first], dot_r)
        pad = max(1, int(round(2 * s)))
        gap = dot_r + max(1, int(round(s)))
        layer = out.copy()
        texts = []
        for n, i in enumerate(nearest_first):
            vertex = grid.vertices[i]
            text = vertex.label if levels else "({}; {})".format(*vertex.index[:2])
            (tw, th), base = cv2.getTextSize(text, _FONT, font_scale, text_t)
            obstacles = np.concatenate([np.array(taken, dtype=np.int64).reshape(-1, 4), dots[:n], dots[n + 1 :]])
            box = _place_label(projection.uv[i], (tw + 2 * pad, th + base + 2 * pad), gap, obstacles, (w_img, h_img))
            taken.append(box)
            label_boxes[i] = box
            cv2.rectangle(layer, box[:2], (box[2] - 1, box[3] - 1), outline, -1)
            color = level_color[vertex.index[2]]
            texts.append((text, (box[0] + pad, box[3] - pad - base), box, color))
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
    if p_cam[2] <= NEAR_M:
        return None
    uv = project_camera_points(p_cam[None], intrinsics)[0]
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
    for k, ((text, color), ((_, th), _base)) in enumerate(zip(rows, sizes)):
        top = y0 + pad + k * line_h
        sw = line_h - pad
        cv2.rectangle(out, (x0 + pad, top), (x0 + pad + sw, top + sw), color, -1)
        _put_text(out, text, (x0 + 2 * pad + sw, top + sw - max(0, (sw - th) // 2)), font_scale, text_t, color)
    return x0, y0, x0 + width, y0 + height

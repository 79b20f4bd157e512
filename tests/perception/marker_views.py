"""Scenes, camera views and image edits shared by the marker and observer tests."""

from __future__ import annotations

import cv2
import numpy as np

from apvlm.core.geometry import look_at_rotation, look_down_rotation, make_transform, rotation_angle
from apvlm.core.scene import packaged_scenes
from apvlm.perception.camera import project_points
from apvlm.perception.marker_layout import card_size
from apvlm.world.sim.world import SimWorld

SCENES = sorted(packaged_scenes())


def look_at(eye, target) -> np.ndarray:
    return make_transform(look_at_rotation(np.asarray(eye), np.asarray(target)), eye)


# Three views besides home that each see four or more markers, from different sides and tilts.
VIEWS = {
    "tilt_x": make_transform(look_down_rotation(rot_x_rad=np.deg2rad(35.0)), [-0.1, 0.1, 0.6]),
    "front": look_at([0.0, -0.05, 0.6], [0.0, 0.45, 0.0]),
    "right": look_at([0.35, 0.25, 0.6], [0.0, 0.4, 0.0]),
}
# Oblique view that sees marker 8 at a grazing angle, far away, beside good markers.
SIDE = look_at([-0.45, 0.0, 0.55], [-0.05, 0.4, 0.0])


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(translation [m], rotation [deg]) between two poses."""
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), float(np.rad2deg(rotation_angle(T_a[:3, :3], T_b[:3, :3])))


def card_mask(world: SimWorld, T_base_cam: np.ndarray, marker_id: int) -> np.ndarray:
    """(H, W) bool: the pixels of marker ``marker_id``'s card (projected with the true pose)."""
    h = 0.5 * card_size(world.markers)
    square = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]])
    T = world.markers.by_id(marker_id).T_base_marker
    uv, _, _ = project_points(square @ T[:3, :3].T + T[:3, 3], T_base_cam, world.intrinsics)
    mask = np.zeros((world.intrinsics.height, world.intrinsics.width), dtype=np.uint8)
    cv2.fillConvexPoly(mask, np.round(uv).astype(np.int32), 1)
    return mask.astype(bool)


def mask_markers(rgb: np.ndarray, world: SimWorld, T_base_cam: np.ndarray, keep: set[int]) -> np.ndarray:
    """Paint every marker card except ``keep`` in the table colour (projected with the true pose)."""
    out = rgb.copy()
    colour = tuple(int(c) for c in np.median(rgb.reshape(-1, 3), axis=0))
    h = 0.5 * card_size(world.markers) * 1.15
    square = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]])
    for marker in world.markers.markers:
        if marker.id in keep:
            continue
        corners = square @ marker.T_base_marker[:3, :3].T + marker.T_base_marker[:3, 3]
        uv, in_front, _ = project_points(corners, T_base_cam, world.intrinsics)
        if in_front.all():
            cv2.fillConvexPoly(out, np.round(uv).astype(np.int32), colour)
    return out

"""Offscreen rendering of RGB, depth and segmentation from the wrist camera or from any pose.

Headless (see :mod:`apvlm.world.sim`): EGL, served by llvmpipe on machines without a GPU.

Every render leaves out the geoms that cannot be in view (frustum culling): a geom whose bounding
box lies wholly outside the camera's view frustum (beside it, in front of its near plane or
beyond its far plane) is not added to the scene, so its vertices are never sent to the
rasteriser. The arm's visual meshes (about 400k vertices on the Panda) are mostly behind or
beside the wrist camera, and llvmpipe's cost grows with the vertices it transforms. The images
are pixel for pixel those of the full scene: the scene has no shadows and no reflections (see
:mod:`apvlm.world.sim.builder`), so a geom outside the frustum contributes to no pixel. With
the camera's ``shadows`` option on, a geom left out casts no shadow into the view either (the
arm above the camera, say): such renders show the shadows of what is in view only.
"""

from __future__ import annotations

import cv2
import mujoco
import numpy as np

from apvlm.core.geometry import matrix_to_quat
from apvlm.perception.camera import opencv_to_mujoco
from apvlm.world.sim.builder import FREE_CAMERA, WRIST_CAMERA

__all__ = ["SceneRenderer"]

_CULLED_GROUP = mujoco.mjNGROUP - 1
"""The geom group a culled geom is moved to while the scene is built (the renderer hides it)."""

_MARGIN_M = 1e-3
"""Slack [m]: a geom is left out only when its bounding box is this far outside the view, or more."""


class SceneRenderer:
    """One MuJoCo renderer for a model, reused for every frame.

    Args:
        model: The compiled model (with the wrist and free cameras of :mod:`builder`).
        width, height: Image size in [px].
        supersample: Colour images are rendered this many times larger in each direction (by a
            second renderer) and averaged down to ``width`` x ``height``; depth and segmentation
            are rendered at their size. The model's offscreen buffer must hold the larger size.
    """

    def __init__(self, model: mujoco.MjModel, *, width: int, height: int, supersample: int = 1) -> None:
        self.model = model
        self.width, self.height = width, height
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        self._colour = (
            self._renderer
            if supersample == 1
            else mujoco.Renderer(model, height=height * supersample, width=width * supersample)
        )
        self._free = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, FREE_CAMERA)
        self._wrist = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, WRIST_CAMERA)
        self._geom_body = model.geom_bodyid.copy()
        self._option = mujoco.MjvOption()
        self._option.geomgroup[_CULLED_GROUP] = 0
        self._cameras = {}
        for cam in (self._free, self._wrist):
            camera = self._cameras[cam] = mujoco.MjvCamera()
            camera.type, camera.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, cam
        # the 8 corners of each geom's bounding box (its frame); planes (rbound 0: unbounded) and
        # geoms already in the hidden group are never moved
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        aabb = model.geom_aabb.reshape(-1, 2, 3)
        self._corners = aabb[:, None, 0, :] + signs[None] * aabb[:, None, 1, :]  # (ngeom, 8, 3)
        self._bounded = model.geom_rbound > 0
        self._cullable = model.geom_group != _CULLED_GROUP

    def close(self) -> None:
        self._renderer.close()
        if self._colour is not self._renderer:
            self._colour.close()

    def place_free_camera(self, data: mujoco.MjData, T_base_cam: np.ndarray) -> None:
        """Put the free camera at ``T_base_cam`` (4, 4), OpenCV axes."""
        self.model.cam_pos[self._free] = T_base_cam[:3, 3]
        self.model.cam_quat[self._free] = matrix_to_quat(opencv_to_mujoco(T_base_cam[:3, :3]))
        mujoco.mj_camlight(self.model, data)

    def _update_scene(
        self, data: mujoco.MjData, T_base_cam: np.ndarray | None, renderer: mujoco.Renderer | None = None
    ) -> None:
        """Build the scene of ``renderer`` (default: the one of the image's size) from the wrist
        camera, or from ``T_base_cam``, without the geoms out of view."""
        renderer = renderer or self._renderer
        if T_base_cam is None:
            camera = self._cameras[self._wrist]
        else:
            self.place_free_camera(data, T_base_cam)
            camera = self._cameras[self._free]
        scene = renderer.scene
        mujoco.mjv_updateCamera(self.model, data, camera, scene)
        # a mono render projects with the average of the scene's two (stereo eye) cameras
        view = mujoco.mjv_averageCamera(scene.camera[0], scene.camera[1])
        out = self._outside_view(data, view) & self._cullable
        groups = self.model.geom_group
        kept = groups[out].copy()
        groups[out] = _CULLED_GROUP
        try:
            renderer.update_scene(data, camera=camera, scene_option=self._option)
        finally:
            groups[out] = kept

    def _outside_view(self, data: mujoco.MjData, view: mujoco.MjvGLCamera) -> np.ndarray:
        """(ngeom,) whether each geom's bounding box lies wholly outside the view frustum.

        A box is outside when all its corners lie beyond one of the frustum's six planes (by
        more than a millimetre). The frustum is the one :func:`mujoco.mjr_render` projects with:
        through the near plane's window ``[center - w, center + w] x [bottom, top]`` at
        ``near``, out to ``far``, with the half width ``w`` from the viewport's aspect unless the
        camera sets it.
        """
        forward, up = np.asarray(view.forward, dtype=float), np.asarray(view.up, dtype=float)
        axes = np.stack([np.cross(forward, up), up, forward])  # camera x (right), y (up), z (ahead)
        xmat = data.geom_xmat.reshape(-1, 3, 3)
        world = data.geom_xpos[:, None, :] + np.einsum("gij,gkj->gki", xmat, self._corners)
        x, y, z = np.moveaxis((world - np.asarray(view.pos, dtype=float)) @ axes.T, -1, 0)  # (ngeom, 8) each
        near, far = float(view.frustum_near), float(view.frustum_far)
        bottom, top, center = float(view.frustum_bottom), float(view.frustum_top), float(view.frustum_center)
        half = float(view.frustum_width) or 0.5 * (top - bottom) * self.width / self.height
        left, right = center - half, center + half
        beyond = (  # signed distance of each corner beyond each plane [m], positive outside
            near - z,
            z - far,
            (near * x - right * z) / np.hypot(near, right),
            (left * z - near * x) / np.hypot(near, left),
            (near * y - top * z) / np.hypot(near, top),
            (bottom * z - near * y) / np.hypot(near, bottom),
        )
        return np.any([d.min(axis=1) > _MARGIN_M for d in beyond], axis=0) & self._bounded

    def rgb(self, data: mujoco.MjData, T_base_cam: np.ndarray | None = None) -> np.ndarray:
        """(H, W, 3) uint8 image from the wrist camera, or from ``T_base_cam`` when given."""
        self._update_scene(data, T_base_cam, self._colour)
        if self._colour is self._renderer:
            return self._renderer.render().copy()
        return cv2.resize(self._colour.render(), (self.width, self.height), interpolation=cv2.INTER_AREA)

    def depth(self, data: mujoco.MjData, T_base_cam: np.ndarray | None = None) -> np.ndarray:
        """(H, W) float32 depth along the optical axis [m]."""
        self._renderer.enable_depth_rendering()
        try:
            self._update_scene(data, T_base_cam)
            return self._renderer.render().astype(np.float32)
        finally:
            self._renderer.disable_depth_rendering()

    def body_ids(self, data: mujoco.MjData, T_base_cam: np.ndarray | None = None) -> np.ndarray:
        """(H, W) int32 id of the body seen at each pixel (-1 for background)."""
        self._renderer.enable_segmentation_rendering()
        try:
            self._update_scene(data, T_base_cam)
            seg = self._renderer.render()
        finally:
            self._renderer.disable_segmentation_rendering()
        ids, types = seg[..., 0], seg[..., 1]
        is_geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
        bodies = np.full(ids.shape, -1, dtype=np.int32)
        bodies[is_geom] = self._geom_body[ids[is_geom]]
        return bodies

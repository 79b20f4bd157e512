"""Offscreen rendering of RGB, depth and segmentation from the wrist camera or from any pose.

Headless (see :mod:`apvlm.world.sim`): EGL, served by llvmpipe on machines without a GPU.
"""

from __future__ import annotations

import mujoco
import numpy as np

from apvlm.core.geometry import matrix_to_quat
from apvlm.perception.camera import opencv_to_mujoco
from apvlm.world.sim.builder import FREE_CAMERA, WRIST_CAMERA

__all__ = ["SceneRenderer"]


class SceneRenderer:
    """One MuJoCo renderer for a model, reused for every frame.

    Args:
        model: The compiled model (with the wrist and free cameras of :mod:`builder`).
        width, height: Image size in [px].
    """

    def __init__(self, model: mujoco.MjModel, *, width: int, height: int) -> None:
        self.model = model
        self.width, self.height = width, height
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        self._free = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, FREE_CAMERA)
        self._wrist = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, WRIST_CAMERA)
        self._geom_body = model.geom_bodyid.copy()

    def close(self) -> None:
        self._renderer.close()

    def place_free_camera(self, data: mujoco.MjData, T_base_cam: np.ndarray) -> None:
        """Put the free camera at ``T_base_cam`` (4, 4), OpenCV axes."""
        self.model.cam_pos[self._free] = T_base_cam[:3, 3]
        self.model.cam_quat[self._free] = matrix_to_quat(opencv_to_mujoco(T_base_cam[:3, :3]))
        mujoco.mj_camlight(self.model, data)

    def _camera(self, data: mujoco.MjData, T_base_cam: np.ndarray | None) -> int:
        if T_base_cam is None:
            return self._wrist
        self.place_free_camera(data, T_base_cam)
        return self._free

    def rgb(self, data: mujoco.MjData, T_base_cam: np.ndarray | None = None) -> np.ndarray:
        """(H, W, 3) uint8 image from the wrist camera, or from ``T_base_cam`` when given."""
        self._renderer.update_scene(data, camera=self._camera(data, T_base_cam))
        return self._renderer.render().copy()

    def depth(self, data: mujoco.MjData, T_base_cam: np.ndarray | None = None) -> np.ndarray:
        """(H, W) float32 depth along the optical axis [m]."""
        self._renderer.enable_depth_rendering()
        try:
            self._renderer.update_scene(data, camera=self._camera(data, T_base_cam))
            return self._renderer.render().astype(np.float32)
        finally:
            self._renderer.disable_depth_rendering()

    def body_ids(self, data: mujoco.MjData, T_base_cam: np.ndarray | None = None) -> np.ndarray:
        """(H, W) int32 id of the body seen at each pixel (-1 for background)."""
        self._renderer.enable_segmentation_rendering()
        try:
            self._renderer.update_scene(data, camera=self._camera(data, T_base_cam))
            seg = self._renderer.render()
        finally:
            self._renderer.disable_segmentation_rendering()
        ids, types = seg[..., 0], seg[..., 1]
        is_geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
        bodies = np.full(ids.shape, -1, dtype=np.int32)
        bodies[is_geom] = self._geom_body[ids[is_geom]]
        return bodies

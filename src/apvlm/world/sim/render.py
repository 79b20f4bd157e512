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

A renderer is a GL context and MuJoCo's render context for the model (its meshes and textures
uploaded: about 90 MiB and 0.2-0.5 s for the Panda on llvmpipe), and a scene. A renderer of
another size for the same model (the oracle's low-resolution look-ahead) can share them
(``share``): it renders into its own corner of the same offscreen buffer, which is what a
context of its own would do, so its images are the same, without a second copy of the meshes.
The frames are made as :class:`mujoco.Renderer` makes them (its depth and segmentation
conversions), with the contexts shared.
"""

from __future__ import annotations

import functools

import cv2
import mujoco
import numpy as np

from apvlm.core.errors import ConfigError
from apvlm.core.geometry import matrix_to_quat
from apvlm.perception.camera import opencv_to_mujoco
from apvlm.world.sim.builder import FREE_CAMERA, WRIST_CAMERA

__all__ = ["SceneRenderer"]


@functools.cache
def _gl_context_class() -> type[mujoco.GLContext]:
    """MuJoCo's GL context without a finaliser of its own, as :class:`mujoco.Renderer` makes
    it: the renderer frees the render context inside it first, then it (a collector that finds
    both unreferenced would otherwise run either finaliser first)."""
    return type("RendererGLContext", (mujoco.GLContext,), {"__del__": lambda self: None})


def _scene_room(model: mujoco.MjModel) -> int:
    """Geoms a scene has room for: twice one for each geom, site, tendon and body of the model,
    and 100, where :class:`mujoco.Renderer` allots 10,000 (8.6 MiB a scene, for about 150 used)."""
    return 2 * (model.ngeom + model.nsite + model.ntendon + model.nbody) + 100


_CULLED_GROUP = mujoco.mjNGROUP - 1
"""The geom group a culled geom is moved to while the scene is built (the renderer hides it)."""

_MARGIN_M = 1e-3
"""Slack [m]: a geom is left out only when its bounding box is this far outside the view, or more."""


class SceneRenderer:
    """One MuJoCo renderer for a model, reused for every frame.

    Args:
        model: The compiled model (with the wrist and free cameras of :mod:`builder`).
        width, height: Image size in [px], at most the model's offscreen buffer.
        share: A renderer of ``model`` whose GL and render contexts this one renders with (it
            must stay open while this one is used); None: contexts of its own.
        supersample: Colour images are rendered this many times larger in each direction (in
            the same offscreen buffer, which must hold that size) and averaged down to ``width``
            x ``height``; depth and segmentation are rendered at their size.

    Raises:
        ConfigError: An image larger than the offscreen buffer, or ``share`` of another model.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        width: int,
        height: int,
        share: SceneRenderer | None = None,
        supersample: int = 1,
    ) -> None:
        buffer = model.vis.global_
        if width * supersample > buffer.offwidth or height * supersample > buffer.offheight:
            raise ConfigError(
                f"{width * supersample} x {height * supersample} px exceeds the offscreen buffer, "
                f"{buffer.offwidth} x {buffer.offheight}"
            )
        if share is not None and share.model is not model:
            raise ConfigError("a renderer shares the contexts of a renderer of the same model only")
        self.model: mujoco.MjModel = model
        self.width, self.height = width, height
        self._owner = share
        if share is None:
            self._gl: mujoco.GLContext | None = _gl_context_class()(width, height)
            self._gl.make_current()
            self._context: mujoco.MjrContext | None = mujoco.MjrContext(
                model, mujoco.mjtFontScale.mjFONTSCALE_150.value
            )
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._context)
            self._context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        else:
            self._gl, self._context = share._gl, share._context
        self._scene = mujoco.MjvScene(model, maxgeom=_scene_room(model))
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._colour_rect = mujoco.MjrRect(0, 0, width * supersample, height * supersample)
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
        """Free the contexts (a renderer that shares them frees nothing)."""
        if self._owner is None and self._context is not None and self._gl is not None:
            with self._gl.as_current():  # as mujoco.Renderer frees them (a no-op once EGL is gone)
                self._context.free()
            self._gl.free()
        self._gl = self._context = None

    def __del__(self) -> None:  # a renderer never closed frees its contexts in the right order too
        if "_context" in self.__dict__:
            self.close()

    def _contexts(self) -> tuple[mujoco.GLContext, mujoco.MjrContext]:
        """The contexts, current; RuntimeError once this renderer (or the one it shares) is closed."""
        gl, context = self._gl, self._context
        if gl is None or context is None or (self._owner is not None and self._owner._context is None):
            raise RuntimeError("the renderer is closed")
        gl.make_current()
        return gl, context

    def place_free_camera(self, data: mujoco.MjData, T_base_cam: np.ndarray) -> None:
        """Put the free camera at ``T_base_cam`` (4, 4), OpenCV axes."""
        self.model.cam_pos[self._free] = T_base_cam[:3, 3]
        self.model.cam_quat[self._free] = matrix_to_quat(opencv_to_mujoco(T_base_cam[:3, :3]))
        mujoco.mj_camlight(self.model, data)

    def _update_scene(self, data: mujoco.MjData, T_base_cam: np.ndarray | None) -> None:
        """Build the scene from the wrist camera, or from ``T_base_cam``, without the geoms out of view."""
        if T_base_cam is None:
            camera = self._cameras[self._wrist]
        else:
            self.place_free_camera(data, T_base_cam)
            camera = self._cameras[self._free]
        scene = self._scene
        mujoco.mjv_updateCamera(self.model, data, camera, scene)
        # a mono render projects with the average of the scene's two (stereo eye) cameras
        view = mujoco.mjv_averageCamera(scene.camera[0], scene.camera[1])
        out = self._outside_view(data, view) & self._cullable
        groups = self.model.geom_group
        kept = groups[out].copy()
        groups[out] = _CULLED_GROUP
        try:
            mujoco.mjv_updateScene(self.model, data, self._option, None, camera, mujoco.mjtCatBit.mjCAT_ALL, scene)
        finally:
            groups[out] = kept
        if scene.ngeom >= scene.maxgeom:  # a full scene drops geoms: never an image without them
            raise RuntimeError(f"the scene has room for {scene.maxgeom} geoms, and the view has more")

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

    def _render(self, *, ids: bool, rect: mujoco.MjrRect | None = None) -> mujoco.MjrContext:
        """Render the scene into ``rect`` (default: the image's), with each geom's id as its
        colour when ``ids`` (segmentation and depth)."""
        _, context = self._contexts()
        flags = self._scene.flags
        kept = flags.copy()
        if ids:  # also for depth, as mujoco.Renderer renders it: more accurate far away
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            mujoco.mjr_render(rect or self._rect, self._scene, context)
        finally:
            np.copyto(flags, kept)
        return context

    def rgb(self, data: mujoco.MjData, T_base_cam: np.ndarray | None = None) -> np.ndarray:
        """(H, W, 3) uint8 image from the wrist camera, or from ``T_base_cam`` when given."""
        self._update_scene(data, T_base_cam)
        rect = self._colour_rect
        context = self._render(ids=False, rect=rect)
        image = np.empty((rect.height, rect.width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(image, None, rect, context)
        image = np.flipud(image)  # GL's rows run bottom up
        if rect.width == self.width:
            return image.copy()
        return cv2.resize(image, (self.width, self.height), interpolation=cv2.INTER_AREA)

    def depth(self, data: mujoco.MjData, T_base_cam: np.ndarray | None = None) -> np.ndarray:
        """(H, W) float32 depth along the optical axis [m]."""
        self._update_scene(data, T_base_cam)
        context = self._render(ids=True)
        buffer = np.empty((self.height, self.width), dtype=np.float32)
        mujoco.mjr_readPixels(None, buffer, self._rect, context)
        # the window depth back to metres, in mujoco.Renderer's float32 and float64 steps
        extent = self.model.stat.extent
        znear = np.float32(self.model.vis.map.znear * extent)
        zfar = np.float32(self.model.vis.map.zfar * extent)
        z = buffer.astype(np.float64)
        if self._scene.camera[0].orthographic:
            z = zfar - z * (zfar - znear)
        else:  # perspective, reversed z
            c = np.float32(-0.5) * (-(zfar + znear) / (zfar - znear)) - np.float32(0.5)
            d = np.float32(-0.5) * (-(np.float32(2) * zfar * znear) / (zfar - znear))
            z = d / (z + c)
        return np.flipud(z.astype(np.float32)).copy()

    def body_ids(self, data: mujoco.MjData, T_base_cam: np.ndarray | None = None) -> np.ndarray:
        """(H, W) int32 id of the body seen at each pixel (-1 for background)."""
        self._update_scene(data, T_base_cam)
        context = self._render(ids=True)
        colours = np.empty((self.height, self.width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(colours, None, self._rect, context)
        image = colours.astype(np.uint32)
        segment = np.flipud(image[..., 0] + image[..., 1] * (2**8) + image[..., 2] * (2**16))  # 0: background
        # a scene geom's segment id + 1 -> the body of its model geom (-1: background, not a geom)
        body_of = np.full(self._scene.ngeom + 1, -1, dtype=np.int32)
        geom = int(mujoco.mjtObj.mjOBJ_GEOM)
        for g in self._scene.geoms[: self._scene.ngeom]:
            if g.segid != -1 and g.objtype == geom and g.objid >= 0:
                body_of[g.segid + 1] = self._geom_body[g.objid]
        return body_of[segment]

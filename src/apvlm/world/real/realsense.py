"""An Intel RealSense camera (D4xx) through its SDK, pyrealsense2: colour with aligned depth.

The camera streams colour (``rgb8``) and, unless turned off, depth (``z16``, at the size the depth
sensor or recording gives for the frame rate, e.g. a D435's 848x480) through an ``rs.pipeline``;
each depth frame is re-projected into the colour camera with ``rs.align`` (the depth sensor's
intrinsics and its extrinsics to the colour sensor), so the depth image is pixel-for-pixel the
colour image's, in [m] (the depth sensor's depth scale), NaN where the camera has no reading
(raw 0). A recording (``.bag`` or ``.db3``, from the RealSense Viewer or ``rs.recorder``) plays
back through the same pipeline with ``device_file=``, frame by frame as this camera reads them
(playback not in real time).

Intrinsics come from the SDK: the colour stream's ``fx, fy, ppx, ppy`` (pixel centres at integer
coordinates, as in OpenCV) and its distortion. The SDK's Brown-Conrady model is OpenCV's
(k1, k2, p1, p2, k3). The D4xx colour sensors report ``inverse_brown_conrady``, which the SDK
(2.59) projects as ``modified_brown_conrady``: the same five coefficients, but the tangential
terms applied to the radially distorted point. For a camera's small coefficients that differs from
OpenCV's model by hundredths of a pixel, so the coefficients are kept when the SDK's projection and
OpenCV's agree within :data:`DISTORTION_TOLERANCE_PX` over the whole image, and refused otherwise,
as are the fisheye models (``ftheta``, ``kannala_brandt4``): such a camera needs ``apvlm calibrate
intrinsics``.
"""

from __future__ import annotations

import time
from pathlib import Path
from types import ModuleType
from typing import Any

import cv2
import numpy as np

from apvlm.perception.camera import Intrinsics
from apvlm.world.real.devices import CameraError, Frame

__all__ = ["RealSenseCamera", "DISTORTION_TOLERANCE_PX", "opencv_distortion"]

# The largest disagreement [px] between the SDK's distortion and OpenCV's that is accepted.
DISTORTION_TOLERANCE_PX = 0.1

_BROWN_CONRADY_FAMILY = ("none", "brown_conrady", "inverse_brown_conrady", "modified_brown_conrady")


def _sdk() -> ModuleType:
    try:
        import pyrealsense2 as rs
    except ImportError:
        raise CameraError(
            "realsense: the RealSense SDK is not installed: pip install 'apvlm[realsense]' (pyrealsense2)"
        ) from None
    return rs


class RealSenseCamera:
    """A :class:`~apvlm.world.real.devices.Camera` on a RealSense device or a recording of one.

    Args:
        serial: The device's serial number; ``None`` takes the first device connected.
        width, height: Size of the colour stream [px] (and of the aligned depth image).
        fps: Frame rate of the streams [Hz].
        depth: Stream depth as well (aligned to colour); ``False`` gives frames without depth.
        device_file: Play back this recording instead of opening a device.
        timeout_s: How long :meth:`capture` waits for a frame [s].

    Attributes:
        name: ``"realsense"``.
        intrinsics: The colour stream's intrinsics from the SDK (see the module docs).
        serial: The device's (or recording's) serial number, ``""`` when it has none.
        depth_scale: Metres per depth unit (from the depth sensor); ``None`` without depth.

    Raises:
        CameraError: No such device or recording, the streams cannot be configured, or the colour
            distortion has no OpenCV equivalent.
    """

    name = "realsense"

    def __init__(
        self,
        serial: str | None = None,
        *,
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        depth: bool = True,
        device_file: str | Path | None = None,
        timeout_s: float = 5.0,
    ) -> None:
        if timeout_s <= 0:
            raise CameraError(f"realsense: timeout_s must be positive, got {timeout_s}")
        rs = _sdk()
        self.timeout_s = timeout_s
        self._depth = depth
        config = rs.config()
        if device_file is not None:
            path = Path(device_file)
            if not path.is_file():
                raise CameraError(f"realsense: no recording at {path}")
            config.enable_device_from_file(str(path), repeat_playback=False)
            where = f"the recording {path}"
        else:
            connected = _connected_serials(rs)
            if not connected or (serial is not None and serial not in connected):
                which = "a RealSense device" if serial is None else f"the RealSense device with serial {serial}"
                found = f"connected: {', '.join(connected)}" if connected else "none is connected"
                raise CameraError(f"realsense: cannot find {which} ({found}; check the USB 3 cable and the udev rules)")
            if serial is not None:
                config.enable_device(serial)
            where = f"the device with serial {serial or connected[0]}"
        config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        if depth:
            # depth at the size the sensor (or recording) gives: rs.align maps it onto the colour image
            config.enable_stream(rs.stream.depth, 0, 0, rs.format.z16, fps)
        self._pipeline = rs.pipeline()
        streams = f"colour rgb8 at {width}x{height}{' and depth z16' if depth else ''}, {fps} Hz"
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as exc:
            raise CameraError(f"realsense: cannot stream {streams} from {where}: {exc}") from None
        self._running = True
        try:
            device = profile.get_device()
            if device_file is not None:
                device.as_playback().set_real_time(False)  # frames as fast as capture() reads them
            supports = device.supports(rs.camera_info.serial_number)
            self.serial = device.get_info(rs.camera_info.serial_number) if supports else ""
            colour = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
            self.intrinsics = Intrinsics(
                width=int(colour.width),
                height=int(colour.height),
                fx=float(colour.fx),
                fy=float(colour.fy),
                cx=float(colour.ppx),
                cy=float(colour.ppy),
                dist=opencv_distortion(colour),
            )
            self.depth_scale: float | None = float(device.first_depth_sensor().get_depth_scale()) if depth else None
        except (CameraError, RuntimeError) as exc:
            self.close()
            if isinstance(exc, CameraError):
                raise
            raise CameraError(f"realsense: {where} started but cannot be read: {exc}") from None
        self._align = rs.align(rs.stream.color) if depth else None
        self._seen: tuple[int, int] = (-1, -1)  # the newest colour and depth frame numbers seen

    def capture(self, *, depth: bool = False) -> Frame:
        """A frame taken after this call: what the SDK delivered before it is dropped first.

        A frameset counts as fresh when its colour frame (and its depth frame) is newer than every
        one delivered before the call, returned or dropped: the SDK's syncer may pass a frame again
        in the next frameset, with the other stream's next frame. The depth, when asked for and
        streamed, is aligned to the colour image (the alignment is skipped when it is not asked).

        Args:
            depth: Give the aligned depth image as well (``None`` when depth is not streamed).

        Raises:
            CameraError: No fresh frame within ``timeout_s``.
        """
        while queued := self._pipeline.poll_for_frames():
            self._seen = self._newest(queued)  # delivered before this call
        deadline = time.monotonic() + self.timeout_s
        while (left := deadline - time.monotonic()) > 0:
            ok, frames = self._pipeline.try_wait_for_frames(max(1, int(left * 1000)))
            if not ok:
                break
            frame = self._fresh(frames, depth=depth)
            if frame is not None:
                return frame
        raise CameraError(f"{self.name}: no frame within {self.timeout_s:g} s (unplugged, or the recording ended?)")

    def _newest(self, frames: Any) -> tuple[int, int]:
        """The colour and depth frame numbers seen so far, counting the frameset ``frames``."""
        colour, depth = frames.get_color_frame(), frames.get_depth_frame()
        return (
            max(self._seen[0], colour.get_frame_number() if colour else -1),
            max(self._seen[1], depth.get_frame_number() if depth else -1),
        )

    def _fresh(self, frames: Any, *, depth: bool) -> Frame | None:
        colour = frames.get_color_frame()
        raw_depth = frames.get_depth_frame() if self._depth else None
        if not colour or (self._depth and not raw_depth):
            return None
        stale = colour.get_frame_number() <= self._seen[0]
        if raw_depth:
            stale = stale or raw_depth.get_frame_number() <= self._seen[1]
        if stale:
            return None  # one of its frames came before the call (or was returned already)
        rgb = np.asanyarray(colour.get_data()).copy()  # copies: the SDK reuses the frames' memory
        metres = None
        if depth and self._align is not None:
            aligned = self._align.process(frames).get_depth_frame()
            if not aligned:
                return None
            z16 = np.asanyarray(aligned.get_data())
            metres = z16.astype(np.float32) * np.float32(self.depth_scale or 0.0)
            metres[z16 == 0] = np.nan
        self._seen = self._newest(frames)
        return Frame(rgb=rgb, depth=metres)

    def close(self) -> None:
        """Stop the streams and release the device (or the recording)."""
        if getattr(self, "_running", False):
            self._running = False
            self._pipeline.stop()


def _connected_serials(rs: ModuleType) -> list[str]:
    """Serial numbers of the RealSense devices connected now (the pipeline takes the first)."""
    devices = rs.context().query_devices()
    return [d.get_info(rs.camera_info.serial_number) for d in devices if d.supports(rs.camera_info.serial_number)]


def opencv_distortion(intrinsics: Any) -> tuple[float, ...]:
    """OpenCV's distortion coefficients (k1, k2, p1, p2, k3) for an SDK ``rs.intrinsics``.

    Accepted when the SDK's own projection (``rs2_project_point_to_pixel``) of rays over the whole
    image and OpenCV's with these coefficients agree within :data:`DISTORTION_TOLERANCE_PX` (see
    the module docs).

    Raises:
        CameraError: A fisheye model, or a Brown-Conrady variant whose coefficients are too large
            for OpenCV's model to match the SDK's.
    """
    rs = _sdk()
    model = intrinsics.model.name
    coeffs = tuple(float(c) for c in intrinsics.coeffs)
    if model not in _BROWN_CONRADY_FAMILY:
        raise CameraError(
            f"realsense: the colour stream's distortion model {model} has no OpenCV pinhole equivalent; "
            "calibrate the camera with apvlm calibrate intrinsics"
        )
    if model == "none" or not any(coeffs):
        return (0.0, 0.0, 0.0, 0.0, 0.0)
    # rays through a grid over the image (pinhole), projected by the SDK and by OpenCV
    u, v = np.meshgrid(np.linspace(0, intrinsics.width - 1, 9), np.linspace(0, intrinsics.height - 1, 7))
    x, y = (u.ravel() - intrinsics.ppx) / intrinsics.fx, (v.ravel() - intrinsics.ppy) / intrinsics.fy
    rays = np.stack([x, y, np.ones_like(x)], axis=1)
    sdk = np.array([rs.rs2_project_point_to_pixel(intrinsics, [float(c) for c in ray]) for ray in rays])
    K = np.array([[intrinsics.fx, 0.0, intrinsics.ppx], [0.0, intrinsics.fy, intrinsics.ppy], [0.0, 0.0, 1.0]])
    projected, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, np.array(coeffs))
    error = float(np.max(np.linalg.norm(projected.reshape(-1, 2) - sdk, axis=1)))
    if not error <= DISTORTION_TOLERANCE_PX:
        raise CameraError(
            f"realsense: the colour stream's {model} distortion {list(coeffs)} differs from OpenCV's model by "
            f"up to {error:.2f} px; calibrate the camera with apvlm calibrate intrinsics"
        )
    return coeffs

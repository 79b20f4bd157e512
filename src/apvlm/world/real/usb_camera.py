"""A USB (UVC) camera, a video file or a stream, through OpenCV's ``VideoCapture``; colour only.

Such a camera reports no intrinsics, so they come from an intrinsics file
(:func:`apvlm.perception.intrinsics_file.load_intrinsics`, written by ``apvlm calibrate
intrinsics``) calibrated at the size the camera delivers; frames of any other size are refused.

A camera's driver keeps a few frames queued (V4L2 uses four buffers), so the frame ``read`` returns
first may be older than the call. :meth:`USBCamera.capture` therefore asks the driver for a
one-frame queue and discards ``stale_frames`` queued frames (``grab``) before decoding the next.
"""

from __future__ import annotations

from urllib.parse import urlsplit, urlunsplit

import cv2
import numpy as np

from apvlm.perception.camera import Intrinsics
from apvlm.world.real.devices import CameraError, Frame

__all__ = ["USBCamera"]


class USBCamera:
    """A :class:`~apvlm.world.real.devices.Camera` read with ``cv2.VideoCapture``.

    Args:
        source: A device index (``0`` is ``/dev/video0``) or a video file path or stream URL.
        intrinsics: The camera's calibrated intrinsics; its size is the size frames must have.
        stale_frames: Frames discarded before each capture (the driver's queue length).

    Attributes:
        name: ``usb:N`` for a device index, else ``usb:`` and the path or URL (without a password).
        intrinsics: As given.

    Raises:
        CameraError: The device or file cannot be opened, or it delivers frames of another size.
    """

    def __init__(self, source: int | str, *, intrinsics: Intrinsics, stale_frames: int = 4) -> None:
        if stale_frames < 0:
            raise CameraError(f"stale_frames must be >= 0, got {stale_frames}")
        self.name = f"usb:{_redacted(source)}"
        self.intrinsics = intrinsics
        self.stale_frames = stale_frames
        self._capture = cv2.VideoCapture(source)
        if not self._capture.isOpened():
            self._capture.release()
            what = f"no video device {source}" if isinstance(source, int) else "no readable video at that path or URL"
            raise CameraError(f"{self.name}: cannot open the camera ({what})")
        if isinstance(source, int):  # a live device: ask for the calibrated size and a short queue
            self._capture.set(cv2.CAP_PROP_FRAME_WIDTH, intrinsics.width)
            self._capture.set(cv2.CAP_PROP_FRAME_HEIGHT, intrinsics.height)
            self._capture.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        width = int(self._capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(self._capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if width > 0 and height > 0:  # some backends report 0 until the first frame; capture checks again
            try:
                self._check_size(width, height)
            except CameraError:
                self._capture.release()
                raise

    def capture(self, *, depth: bool = False) -> Frame:
        """The next frame after the queued ones, as RGB; no depth (whatever ``depth`` asks).

        Raises:
            CameraError: No frame came (device unplugged, end of the file) or it has the wrong size.
        """
        for _ in range(self.stale_frames):
            if not self._capture.grab():
                break  # the read below reports it
        ok, image = self._capture.read()
        if not ok or image is None:
            raise CameraError(f"{self.name}: no frame from the camera (unplugged, busy, or the end of the video)")
        self._check_size(image.shape[1], image.shape[0])
        code = cv2.COLOR_GRAY2RGB if image.ndim == 2 else cv2.COLOR_BGR2RGB
        return Frame(rgb=np.ascontiguousarray(cv2.cvtColor(image, code)), depth=None)

    def close(self) -> None:
        """Release the device."""
        self._capture.release()

    def _check_size(self, width: int, height: int) -> None:
        expected = (self.intrinsics.width, self.intrinsics.height)
        if (width, height) != expected:
            raise CameraError(
                f"{self.name}: the camera delivers {width}x{height} frames but the intrinsics are for "
                f"{expected[0]}x{expected[1]}; calibrate at {width}x{height} (apvlm calibrate intrinsics) "
                "or give the intrinsics of this size"
            )


def _redacted(source: int | str) -> str:
    """The source as text for names and messages, with any password in a URL replaced by ``***``."""
    if isinstance(source, int):
        return str(source)
    parts = urlsplit(source)
    if parts.password is None:
        return source
    netloc = parts.netloc.rsplit("@", 1)[1]
    user = f"{parts.username}:***@" if parts.username else "***@"
    return urlunsplit(parts._replace(netloc=user + netloc))

"""The RealSense camera on a recording: sim renders fed to the SDK's software device, recorded.

A software device added to a context does not reach ``rs.pipeline`` (pyrealsense2 2.59), so its
frames are recorded with ``rs.recorder`` and played back through the pipeline, as a recording
from the RealSense Viewer would be. Frame k of a recording is the sim's render with its top-left
pixel set to (k, 0, 0), so a test can tell which frame it got.

The recorded depth sensor is a camera of its own, as a D4xx's is: a wider field of view at a
smaller size (424x240), 5 cm to the side of the colour camera, its depth rendered from there. Only
``rs.align`` with the recorded intrinsics and extrinsics turns that into the colour camera's depth.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

rs = pytest.importorskip("pyrealsense2", reason="the RealSense camera needs its SDK: pip install 'apvlm[realsense]'")

from apvlm.core.geometry import invert_transform, make_transform  # noqa: E402
from apvlm.core.scene import load_scene  # noqa: E402
from apvlm.perception.camera import Intrinsics  # noqa: E402
from apvlm.world.protocol import Observation  # noqa: E402
from apvlm.world.real.devices import Camera, CameraError  # noqa: E402
from apvlm.world.real.realsense import RealSenseCamera, opencv_distortion  # noqa: E402
from apvlm.world.sim.robots import CameraConfig  # noqa: E402
from apvlm.world.sim.world import SimWorld  # noqa: E402

DEPTH_UNITS = 0.001  # [m] per z16 step, as a D4xx
N_FRAMES = 8
SERIAL = "000123456789"
# A D455's colour coefficients are this size; these are made up.
BROWN_CONRADY = (-0.0557, 0.0670, -0.0002, 0.0007, -0.0215)
# The depth sensor: a D435's depth field of view (87 x 58 deg) at 424x240 px, 5 cm along the
# colour camera's x axis (its imagers are centimetres apart).
DEPTH_CAMERA = CameraConfig(width=424, height=240, fovy_deg=58.0)
T_COLOUR_DEPTH = make_transform(np.eye(3), [0.05, 0.0, 0.0])
HOLE = (slice(40, 70), slice(100, 140))  # depth pixels without readings (raw 0), on the table
STEP = DEPTH_UNITS / 2 + 1e-6  # z16 rounding


@dataclass(frozen=True)
class Views:
    """What the recording holds: the colour camera's render, the depth camera's from its own pose."""

    colour: Observation  # rgb and (the truth to compare with) depth, colour intrinsics
    depth: Observation  # depth, depth intrinsics, from T_base_colour @ T_COLOUR_DEPTH


@pytest.fixture(scope="module")
def views(sim_world) -> Views:
    # the goal view (looking down at 35 deg) rolled about the optical axis: the table's depth then
    # changes along the image's x axis too, the direction the depth camera is offset in
    roll = np.deg2rad(40.0)
    R_roll = np.array([[np.cos(roll), -np.sin(roll), 0.0], [np.sin(roll), np.cos(roll), 0.0], [0.0, 0.0, 1.0]])
    T_base_colour = sim_world.T_base_goal @ make_transform(R_roll, np.zeros(3))
    colour = sim_world.render_view(T_base_colour, depth=True)
    with SimWorld(load_scene("mug_inclined"), "panda", camera=DEPTH_CAMERA) as depth_world:
        depth = depth_world.render_view(T_base_colour @ T_COLOUR_DEPTH, depth=True)
    return Views(colour=colour, depth=depth)


def _stamped(rgb: np.ndarray, k: int) -> np.ndarray:
    out = rgb.copy()
    out[0, 0] = (k, 0, 0)
    return out


def _sdk_intrinsics(K: Intrinsics, model, coeffs=(0.0,) * 5):
    intrinsics = rs.intrinsics()
    intrinsics.width, intrinsics.height = K.width, K.height
    intrinsics.fx, intrinsics.fy, intrinsics.ppx, intrinsics.ppy = float(K.fx), float(K.fy), float(K.cx), float(K.cy)
    intrinsics.model = model
    intrinsics.coeffs = list(coeffs)
    return intrinsics


def _sdk_extrinsics(T_to_from: np.ndarray):
    """``rs.extrinsics`` from a sensor to another, ``T_to_from``: the SDK maps a point p in the
    ``from`` sensor's frame to R p + t in the ``to`` sensor's (R column-major), so depth -> colour
    holds the depth camera's origin in the colour frame; ``rs.align`` applied that way round matches
    the colour camera's render, and fails this file's test the other way round."""
    extrinsics = rs.extrinsics()
    extrinsics.rotation = [float(v) for v in T_to_from[:3, :3].ravel(order="F")]
    extrinsics.translation = [float(v) for v in T_to_from[:3, 3]]
    return extrinsics


def _record(path: Path, rgb: np.ndarray, K: Intrinsics, coeffs=(0.0,) * 5, depth: Observation | None = None) -> None:
    """Record ``N_FRAMES`` stamped copies of ``rgb`` (and ``depth``'s depth as z16, its own sensor)."""
    device = rs.software_device()
    device.register_info(rs.camera_info.name, "apvlm sim D4xx")
    device.register_info(rs.camera_info.serial_number, SERIAL)
    streams = [("RGB Camera", rs.stream.color, rs.format.rgb8, 3, K, coeffs)]
    if depth is not None:
        streams.append(("Stereo Module", rs.stream.depth, rs.format.z16, 2, depth.intrinsics, (0.0,) * 5))
    sensors, profiles = [], []
    for uid, (name, stream, fmt, bpp, intrinsics, dist) in enumerate(streams):
        sensor = device.add_sensor(name)
        video = rs.video_stream()
        video.type, video.index, video.uid = stream, 0, uid
        video.width, video.height, video.fps, video.bpp, video.fmt = intrinsics.width, intrinsics.height, 30, bpp, fmt
        video.intrinsics = _sdk_intrinsics(intrinsics, rs.distortion.brown_conrady, dist)
        profiles.append(sensor.add_video_stream(video).as_video_stream_profile())
        sensors.append(sensor)
    if depth is not None:
        sensors[1].add_read_only_option(rs.option.depth_units, DEPTH_UNITS)
        # depth -> colour: a point in the depth camera's frame to the colour camera's, T_colour_depth
        profiles[1].register_extrinsics_to(profiles[0], _sdk_extrinsics(T_COLOUR_DEPTH))
    device.create_matcher(rs.matchers.default)
    recorder = rs.recorder(str(path), device)
    sync = rs.syncer()
    for sensor, profile in zip(sensors, profiles):
        sensor.open(profile)
        sensor.start(sync)
    images = [rgb] if depth is None else [rgb, _z16(depth.depth)]
    keep = []  # the SDK reads the pixels when the frame is dispatched
    for k in range(N_FRAMES):
        for n, (sensor, profile, stream) in enumerate(zip(sensors, profiles, streams)):
            frame = rs.software_video_frame()
            frame.pixels = np.ascontiguousarray(_stamped(images[0], k) if n == 0 else images[1])
            keep.append(frame.pixels)
            frame.bpp = stream[3]
            frame.stride = stream[4].width * frame.bpp
            frame.timestamp = 1000.0 + k * 1000.0 / 30
            frame.domain = rs.timestamp_domain.hardware_clock
            frame.frame_number = k
            frame.profile = profile
            sensor.on_video_frame(frame)
        assert sync.try_wait_for_frames(1000)[0]
    for sensor in sensors:
        sensor.stop()
        sensor.close()
    recorder.pause()
    del recorder, sensors, profiles, device
    gc.collect()  # the recorder writes the file's index when it is destroyed


def _z16(depth_m: np.ndarray) -> np.ndarray:
    z16 = np.where(np.isfinite(depth_m), np.round(depth_m / DEPTH_UNITS), 0).astype(np.uint16)
    z16[HOLE] = 0  # a patch without readings
    return z16


@pytest.fixture(scope="module")
def recording(tmp_path_factory, views) -> Path:
    path = tmp_path_factory.mktemp("realsense") / "sim.db3"
    _record(path, views.colour.rgb, views.colour.intrinsics, depth=views.depth)
    return path


@pytest.fixture(scope="module")
def colour_recording(tmp_path_factory, views) -> Path:
    """Colour only, with Brown-Conrady distortion in the stream's intrinsics."""
    path = tmp_path_factory.mktemp("realsense") / "colour.db3"
    _record(path, views.colour.rgb, views.colour.intrinsics, coeffs=BROWN_CONRADY)
    return path


@pytest.fixture
def camera(recording):
    cam = RealSenseCamera(device_file=recording, timeout_s=0.5)
    yield cam
    cam.close()


def _stamp(rgb: np.ndarray) -> int:
    return int(rgb[0, 0, 0])


def _seen_from_the_depth_camera(views: Views) -> tuple[np.ndarray, np.ndarray]:
    """Colour pixels whose surface point the depth camera sees, and those it sees in :data:`HOLE`.

    Each colour pixel's point (from the colour camera's true depth) is taken to the depth camera
    and projected; the depth camera sees it when its own render there is that point's depth.
    """
    K, Kd = views.colour.intrinsics, views.depth.intrinsics
    v, u = np.mgrid[0 : K.height, 0 : K.width].astype(float)
    z = views.colour.depth.astype(float)
    points = np.stack([(u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z], axis=-1)
    T_depth_colour = invert_transform(T_COLOUR_DEPTH)
    points = points @ T_depth_colour[:3, :3].T + T_depth_colour[:3, 3]
    ud = np.rint(Kd.fx * points[..., 0] / points[..., 2] + Kd.cx).astype(int)
    vd = np.rint(Kd.fy * points[..., 1] / points[..., 2] + Kd.cy).astype(int)
    inside = (ud >= 0) & (ud < Kd.width) & (vd >= 0) & (vd < Kd.height)
    rendered = views.depth.depth[vd.clip(0, Kd.height - 1), ud.clip(0, Kd.width - 1)]
    seen = inside & (np.abs(rendered - points[..., 2]) < 0.005)
    rows, cols = HOLE
    in_hole = (vd >= rows.start) & (vd < rows.stop) & (ud >= cols.start) & (ud < cols.stop)
    return seen, seen & in_hole


def test_reports_the_recorded_colour_intrinsics_and_serial(camera, views):
    K = views.colour.intrinsics
    assert camera.name == "realsense"
    assert camera.serial == SERIAL
    as_float32 = [float(np.float32(v)) for v in (K.fx, K.fy, K.cx, K.cy)]
    got = camera.intrinsics
    assert (got.width, got.height) == (K.width, K.height)
    assert [got.fx, got.fy, got.cx, got.cy] == as_float32
    assert got.dist == (0.0,) * 5
    assert camera.depth_scale == pytest.approx(DEPTH_UNITS, rel=1e-6)


def test_frames_are_the_rgb_and_the_depth_aligned_to_it_in_metres(camera, views):
    camera_: Camera = camera
    frame = camera_.capture(depth=True)
    k = _stamp(frame.rgb)
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == views.colour.rgb.shape
    np.testing.assert_array_equal(frame.rgb, _stamped(views.colour.rgb, k))

    depth, truth = frame.depth, views.colour.depth
    assert depth is not None and depth.dtype == np.float32 and depth.shape == truth.shape
    seen, hole = _seen_from_the_depth_camera(views)
    assert hole.sum() > 1000
    inner = cv2.erode(hole.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    assert np.isnan(depth[inner]).all(), "raw 0 (no reading) must come back as NaN, where the colour camera sees it"

    # where the depth camera sees what the colour camera does, away from depth edges and the hole
    kernel = np.ones((5, 5), np.uint8)
    edges = cv2.dilate(truth, kernel) - cv2.erode(truth, kernel) > 0.01
    region = cv2.erode((seen & ~edges).astype(np.uint8), kernel).astype(bool)
    region &= ~cv2.dilate(hole.astype(np.uint8), np.ones((15, 15), np.uint8)).astype(bool)
    assert region.mean() > 0.6
    valid = np.isfinite(depth) & region
    # rs.align splats each depth pixel onto the colour pixels its corners reach, as z16
    assert valid.sum() > 0.95 * region.sum()
    error = np.abs(depth - truth)[valid]
    assert np.median(error) <= 2 * STEP
    assert np.mean(error <= 0.003) > 0.97

    # the depth camera's own image, resized, is not the colour camera's depth (without rs.align)
    unaligned = cv2.resize(views.depth.depth, (truth.shape[1], truth.shape[0]), interpolation=cv2.INTER_NEAREST)
    assert np.mean(np.abs(unaligned - truth)[region] <= 0.003) < 0.2


def test_capture_drops_the_frame_queued_before_the_call(camera):
    first = _stamp(camera.capture().rgb)
    time.sleep(0.3)  # the playback queues the next frameset meanwhile
    second = _stamp(camera.capture().rgb)
    assert second >= first + 2
    assert second < N_FRAMES


def test_no_frame_in_time_is_a_camera_error(camera):
    stamps = []
    with pytest.raises(CameraError, match=r"realsense: no frame within 0\.5 s"):
        for _ in range(N_FRAMES + 1):  # the recording ends
            stamps.append(_stamp(camera.capture().rgb))
    assert stamps == sorted(set(stamps)) and len(stamps) >= 2, "each frame is newer than the last"


def test_colour_only_with_brown_conrady_distortion(colour_recording, views):
    camera = RealSenseCamera(device_file=colour_recording, depth=False, timeout_s=0.5)
    try:
        assert camera.intrinsics.dist == pytest.approx(BROWN_CONRADY, rel=1e-6)
        assert camera.depth_scale is None
        frame = camera.capture(depth=True)
        assert frame.depth is None
        np.testing.assert_array_equal(frame.rgb, _stamped(views.colour.rgb, _stamp(frame.rgb)))
    finally:
        camera.close()


def test_a_missing_recording_or_wrong_stream_size_is_a_camera_error(tmp_path, recording):
    with pytest.raises(CameraError, match=r"realsense: no recording at .*none\.db3"):
        RealSenseCamera(device_file=tmp_path / "none.db3")
    with pytest.raises(
        CameraError, match=r"cannot stream colour rgb8 at 1280x720 and depth z16, 30 Hz from the recording"
    ):
        RealSenseCamera(device_file=recording, width=1280, height=720)


# -- distortion models: what the SDK's projection does, in OpenCV's terms ----------------------

K_D4 = Intrinsics(width=640, height=480, fx=606.0, fy=605.5, cx=321.2, cy=244.7)


def _sdk_project(intrinsics, rays: np.ndarray) -> np.ndarray:
    return np.array([rs.rs2_project_point_to_pixel(intrinsics, list(map(float, p))) for p in rays])


def _rays() -> np.ndarray:
    x, y = np.meshgrid(np.linspace(-0.5, 0.5, 7), np.linspace(-0.38, 0.38, 5))
    return np.stack([x.ravel(), y.ravel(), np.ones(x.size)], axis=1)


@pytest.mark.parametrize("model", ["brown_conrady", "inverse_brown_conrady", "modified_brown_conrady"])
def test_brown_conrady_coefficients_project_as_the_sdk_does(model):
    intrinsics = _sdk_intrinsics(K_D4, getattr(rs.distortion, model), BROWN_CONRADY)
    dist = opencv_distortion(intrinsics)
    assert dist == pytest.approx(BROWN_CONRADY, rel=1e-6)
    opencv, _ = cv2.projectPoints(_rays(), np.zeros(3), np.zeros(3), K_D4.K, np.array(dist))
    np.testing.assert_allclose(opencv.reshape(-1, 2), _sdk_project(intrinsics, _rays()), atol=0.1)


def test_zero_coefficients_are_no_distortion_whatever_the_model():
    intrinsics = _sdk_intrinsics(K_D4, rs.distortion.inverse_brown_conrady)
    assert opencv_distortion(intrinsics) == (0.0,) * 5


def test_inverse_brown_conrady_too_far_from_opencv_is_refused():
    strong = (0.45, -0.2, 0.02, -0.02, 0.1)  # radial times tangential: pixels apart at the corners
    with pytest.raises(CameraError, match=r"inverse_brown_conrady distortion .* differs from OpenCV's model by up to"):
        opencv_distortion(_sdk_intrinsics(K_D4, rs.distortion.inverse_brown_conrady, strong))
    assert opencv_distortion(_sdk_intrinsics(K_D4, rs.distortion.brown_conrady, strong)) == pytest.approx(strong)


@pytest.mark.parametrize("model", ["kannala_brandt4", "ftheta"])
def test_fisheye_models_are_refused(model):
    intrinsics = _sdk_intrinsics(K_D4, getattr(rs.distortion, model), (0.1, 0.01, 0.0, 0.0, 0.0))
    with pytest.raises(CameraError, match=rf"distortion model {model} has no OpenCV pinhole equivalent"):
        opencv_distortion(intrinsics)


def test_no_connected_device_is_a_camera_error_naming_the_serial():
    if len(rs.context().query_devices()) > 0:
        pytest.skip("a RealSense device is connected to this machine")
    with pytest.raises(CameraError, match=r"cannot find a RealSense device \(none is connected"):
        RealSenseCamera()
    with pytest.raises(CameraError, match=r"cannot find the RealSense device with serial 012345 \(none is connected"):
        RealSenseCamera("012345")

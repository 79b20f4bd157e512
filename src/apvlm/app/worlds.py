"""The one place that builds a world: the robots there are, a simulated world for a trial, and a
real arm with its camera and twin.

Code above this module drives a :class:`~apvlm.world.World` and never names the simulator.
The simulator and the drivers are imported when a world is built, so that reading :data:`ROBOTS`
(the CLI's ``--robot`` choices) stays cheap.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from apvlm.core.errors import ConfigError
from apvlm.world.real.safety import Confirm, Safety
from apvlm.world.sim.robots import ROBOTS as _ROBOT_SPECS

if TYPE_CHECKING:
    from apvlm.core.scene import Scene
    from apvlm.world.real.devices import Arm, Camera
    from apvlm.world.real.world import RealWorld
    from apvlm.world.sim.world import SimWorld

__all__ = [
    "ROBOTS",
    "ARM_DRIVERS",
    "DEFAULT_TWIN",
    "default_robot",
    "HardwareOptions",
    "make_world",
    "release_worlds",
    "simulator",
    "make_real_world",
    "parse_arm",
    "connect_arm",
]

ROBOTS: tuple[str, ...] = tuple(_ROBOT_SPECS)
"""The robot names every command and sweep file accepts, from the robot models themselves."""


def simulator() -> type[SimWorld]:
    """The simulated world's class, its module imported on first call (MuJoCo, the renderer and
    the planner)."""
    from apvlm.world.sim.world import SimWorld

    return SimWorld


def make_world(scene: Scene, robot: str, *, seed: int | None = None) -> SimWorld:
    """The simulated world of one trial: ``scene`` on ``robot``, jittered by ``seed`` (None: as written)."""
    return simulator()(scene, robot, seed=seed)


def release_worlds() -> None:
    """Close the simulated worlds' models and renderers the process keeps for its next episode
    (:mod:`apvlm.world.sim.pool`, about 150 MiB a world) and give their memory back: for a
    process that runs no more episodes (``apvlm run``, before its episode page)."""
    if "apvlm.world.sim.pool" in sys.modules:  # no simulated world was built otherwise
        from apvlm.core.memory import release_free_memory
        from apvlm.world.sim.pool import POOL

        POOL.clear()
        release_free_memory()


ARM_DRIVERS: tuple[str, ...] = ("franky", "ur")
"""The ``--arm DRIVER:HOST`` drivers: franky (Franka FR3 / Panda) and ur (ur_rtde)."""

DEFAULT_TWIN: dict[str | None, str] = {None: "panda", "franky": "fr3", "ur": "ur5e"}
"""The robot model when none is named: the paper's Panda in simulation, the arm franky's PyPI wheel
drives (an FR3; a Panda's joint limits are narrower in places) and the UR5e."""


def default_robot(arm: str | None) -> str:
    """The robot model for ``--arm`` (None: the simulation) when ``--robot`` names none."""
    return DEFAULT_TWIN[parse_arm(arm)[0] if arm else None]


@dataclass(frozen=True)
class HardwareOptions:
    """What a real episode runs on; plain values, as the command line gives them.

    Attributes:
        arm: ``franky:HOST`` or ``ur:HOST``.
        camera: ``realsense``, ``realsense:SERIAL``, ``usb:N`` (or ``usb:PATH``), or ``twin`` (renders
            the twin at the arm's measured joints: dry runs, teaching, CI).
        handeye: The hand-eye file (``apvlm calibrate handeye`` writes it); None: the twin
            model's nominal camera mount (good enough only for the twin camera and for the first
            poses of a hand-eye calibration).
        markers: The marker layout file of the real table; None: the paper's layout.
        intrinsics: A USB camera's intrinsics file (``apvlm calibrate intrinsics`` writes it).
        safety: Workspace, speed, dry run.
        realtime: franky's real-time check of the kernel libfranka needs: ``enforce``, or
            ``ignore`` (allowed, but motions may abort when packets arrive late; franky-sim on
            loopback needs it on a kernel without PREEMPT_RT).
        read_only: Connect without the right to command the arm (a UR without ur_rtde's control
            script, which would stop a pendant program or block freedrive); a dry run implies it.
    """

    arm: str
    camera: str = "twin"
    handeye: Path | None = None
    markers: Path | None = None
    intrinsics: Path | None = None
    safety: Safety = Safety()
    realtime: str = "enforce"
    read_only: bool = False

    @property
    def driver(self) -> str:
        return parse_arm(self.arm)[0]


def parse_arm(spec: str) -> tuple[str, str]:
    """``DRIVER:HOST`` -> (driver, host); :class:`ConfigError` naming the choices otherwise."""
    driver, _, host = spec.partition(":")
    if driver not in ARM_DRIVERS or not host:
        raise ConfigError(f"--arm must be DRIVER:HOST with DRIVER one of {', '.join(ARM_DRIVERS)}, got {spec!r}")
    return driver, host


def connect_arm(spec: str, *, speed: float, realtime: str = "enforce", control: bool = True) -> Arm:
    """Connect to the arm of ``spec`` (``franky:HOST``, ``ur:HOST``) at ``speed`` (a fraction of its
    maximum); ``realtime`` is franky's kernel check (see :class:`HardwareOptions`). With ``control``
    False a UR is opened read-only (ur_rtde's control script is not uploaded: a dry run)."""
    driver, host = parse_arm(spec)
    if driver == "franky":
        from apvlm.world.real.franky_arm import FrankyArm

        return FrankyArm(host, dynamics_factor=speed, realtime_config=realtime)
    from apvlm.world.real.ur_arm import MAX_JOINT_SPEED, URArm

    return URArm(host, speed=speed * MAX_JOINT_SPEED, acceleration=speed * UR_FULL_SPEED_ACCELERATION, control=control)


UR_FULL_SPEED_ACCELERATION = 4.0
"""rad/s^2: the UR joint acceleration ``--speed`` 1 would mean (``--speed`` scales it, as it scales
the UR's top joint speed)."""


def _open_camera(options: HardwareOptions) -> Camera | None:
    """The real camera of ``options`` (None for the twin camera, which needs the twin first)."""
    kind, _, arg = options.camera.partition(":")
    if kind == "twin" and not arg:
        return None
    if kind == "realsense":
        from apvlm.world.real.realsense import RealSenseCamera

        return RealSenseCamera(serial=arg or None)
    if kind == "usb" and arg:
        from apvlm.perception.intrinsics_file import load_intrinsics
        from apvlm.world.real.usb_camera import USBCamera

        if options.intrinsics is None:
            raise ConfigError("--camera usb:N needs --intrinsics FILE (apvlm calibrate intrinsics writes one)")
        source: int | str = int(arg) if arg.isdigit() else arg
        return USBCamera(source, intrinsics=load_intrinsics(options.intrinsics))
    raise ConfigError(f"--camera must be realsense, realsense:SERIAL, usb:N, usb:PATH or twin, got {options.camera!r}")


def make_real_world(scene: Scene, robot: str, options: HardwareOptions, *, confirm: Confirm | None = None) -> RealWorld:
    """The real world of ``options``: its arm and camera, the hand-eye transform, and the twin of
    ``scene`` on ``robot`` (the arm's model), with its camera mounted by the hand-eye transform.

    Raises:
        ConfigError: A bad spec or file, a driver or robot pair apvlm does not know, a camera
            or arm that cannot be reached (one line each).
    """
    from apvlm.core.geometry import invert_transform, matrix_to_euler_xyz
    from apvlm.perception.marker_layout import default_layout, load_layout
    from apvlm.world.real.frames import controller_frames
    from apvlm.world.real.twin_camera import TwinCamera
    from apvlm.world.real.world import RealWorld
    from apvlm.world.sim.robots import CameraConfig, robot_spec, with_mount
    from apvlm.world.sim.world import SimWorld

    driver, _ = parse_arm(options.arm)
    frames = controller_frames(driver, robot)
    layout = load_layout(options.markers) if options.markers is not None else default_layout()
    if options.handeye is not None:
        from apvlm.world.real.handeye import load_handeye

        handeye = load_handeye(options.handeye)
        for what, theirs, ours in (("driver", handeye.driver, driver), ("robot", handeye.robot, robot)):
            if theirs is not None and theirs != ours:
                raise ConfigError(
                    f"{options.handeye}: this hand-eye file was calibrated with {what} {theirs!r}, not {ours!r}"
                )
        T_flange_cam = handeye.T_flange_cam
    else:
        nominal = with_mount(CameraConfig(), robot_spec(robot))
        T_flange_cam = frames.T_flange_twinflange @ _mount_matrix(nominal)
    T_twinflange_cam = invert_transform(frames.T_flange_twinflange) @ T_flange_cam
    camera = _open_camera(options)
    try:
        K = camera.intrinsics if camera is not None else None
        default = CameraConfig()
        px, py, pz = (float(v) for v in T_twinflange_cam[:3, 3])
        ex, ey, ez = (float(v) for v in np.rad2deg(matrix_to_euler_xyz(T_twinflange_cam[:3, :3])))
        mount = CameraConfig(
            width=K.width if K else default.width,
            height=K.height if K else default.height,
            fovy_deg=K.fovy_deg if K else default.fovy_deg,
            mount_pos=(px, py, pz),
            mount_euler_deg=(ex, ey, ez),
        )
        twin = SimWorld(scene, robot, camera=mount, markers=layout, bounds=options.safety.workspace)
        try:
            if camera is None:
                camera = TwinCamera(twin)
            arm = connect_arm(
                options.arm,
                speed=options.safety.speed,
                realtime=options.realtime,
                control=not (options.safety.dry_run or options.read_only),
            )
        except BaseException:
            twin.close()
            raise
    except BaseException:
        if camera is not None:
            camera.close()
        raise
    return RealWorld(
        arm,
        camera,
        twin,
        frames=frames,
        T_flange_cam=T_flange_cam,
        safety=options.safety,
        markers=layout,
        confirm=confirm,
    )


def _mount_matrix(camera) -> np.ndarray:
    from apvlm.core.geometry import euler_xyz_to_matrix, make_transform

    return make_transform(euler_xyz_to_matrix(np.deg2rad(camera.mount_euler_deg)), np.asarray(camera.mount_pos))

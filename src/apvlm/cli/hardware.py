"""The command line of real arms: the options ``apvlm run --arm ...``, ``apvlm robot check`` and
``apvlm calibrate handeye`` share, ``--confirm``'s prompt, and ``apvlm robot check``."""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from apvlm.cli.exit_codes import ExitCode
from apvlm.cli.terminal_text import printable
from apvlm.core.errors import ConfigError

if TYPE_CHECKING:
    from apvlm.app.worlds import HardwareOptions
    from apvlm.world.real.safety import Confirm, MotionPreview

__all__ = ["add_hardware_arguments", "hardware_options", "confirm_prompt", "add_robot_arguments"]


def add_hardware_arguments(
    parser: argparse.ArgumentParser,
    *,
    arm_required: bool = False,
    camera: str = "twin",
    handeye_help: str = "hand-eye file from `apvlm calibrate handeye`",
) -> None:
    """The options that put a command on a real arm: ``--arm``, ``--camera``, ``--handeye``,
    ``--markers``, ``--intrinsics``, ``--speed``, ``--workspace``, ``--confirm``, ``--dry-run``
    (read them with :func:`hardware_options`).

    Args:
        parser: The command's parser.
        arm_required: ``--arm`` must be given (a command that only runs on a real arm); when
            False, no ``--arm`` means the simulation.
        camera: ``--camera``'s default.
        handeye_help: ``--handeye``'s help: what the file is for in this command.
    """
    group = parser.add_argument_group("on a real arm (README: On a real arm)")
    group.add_argument(
        "--arm",
        metavar="DRIVER:HOST",
        required=arm_required,
        help="franky:HOST (Franka) or ur:HOST (ur_rtde)" + ("" if arm_required else "; unset: simulate"),
    )
    group.add_argument(
        "--camera",
        default=camera,
        help="realsense, realsense:SERIAL, usb:N, usb:PATH, or twin (the twin rendered at the arm's joints); "
        f"default {camera}",
    )
    group.add_argument("--handeye", metavar="FILE", help=handeye_help)
    group.add_argument("--markers", metavar="FILE", help="the marker layout of the real table (default: the paper's)")
    group.add_argument(
        "--intrinsics",
        metavar="FILE",
        help="a USB camera's intrinsics: .toml (`apvlm calibrate intrinsics`), OpenCV .yaml/.xml, or .json",
    )
    group.add_argument(
        "--speed", type=float, default=0.1, help="fraction of the arm's top speed (default 0.1, at most 0.5)"
    )
    group.add_argument(
        "--workspace",
        metavar="X0,Y0,Z0,X1,Y1,Z1",
        help="the box the camera must stay in [m, base frame] (default: the simulation's)",
    )
    group.add_argument(
        "--realtime",
        choices=["enforce", "ignore"],
        default="enforce",
        help="franky: refuse (enforce) or allow (ignore) a kernel without real-time scheduling, e.g. for franky-sim",
    )
    group.add_argument("--confirm", action="store_true", help="show each motion and wait for Enter before it")
    group.add_argument("--dry-run", action="store_true", help="plan and show every motion; never move the arm")


def hardware_options(args: argparse.Namespace, *, need_handeye: bool = True) -> HardwareOptions | None:
    """The real arm of the :func:`add_hardware_arguments` options, or None (no ``--arm``) to simulate.

    Args:
        args: The parsed arguments.
        need_handeye: A real camera (not ``twin``) needs ``--handeye``; False for the hand-eye
            calibration itself, where it is only a starting guess (none: the nominal mount).

    Raises:
        ConfigError: A bad or inconsistent option (one line naming it).
    """
    from apvlm.app.worlds import HardwareOptions, parse_arm
    from apvlm.world.protocol import WorkspaceBounds
    from apvlm.world.real.safety import Safety

    if args.arm is None:
        used = [
            f"--{n.replace('_', '-')}" for n in ("handeye", "markers", "intrinsics", "workspace") if getattr(args, n)
        ]
        used += [f"--{n.replace('_', '-')}" for n in ("confirm", "dry_run") if getattr(args, n, False)]
        if used:
            raise ConfigError(f"{', '.join(used)} set up a real arm: give --arm DRIVER:HOST too")
        return None
    parse_arm(args.arm)
    workspace = WorkspaceBounds()
    if args.workspace:
        try:
            values = [float(v) for v in args.workspace.split(",")]
        except ValueError:
            values = []
        if len(values) != 6:
            raise ConfigError(f"--workspace must be six numbers X0,Y0,Z0,X1,Y1,Z1 [m], got {args.workspace!r}")
        workspace = WorkspaceBounds(lo=(values[0], values[1], values[2]), hi=(values[3], values[4], values[5]))
    for name in ("handeye", "markers", "intrinsics"):
        value = getattr(args, name)
        if value is not None and not Path(value).expanduser().is_file():
            raise ConfigError(f"--{name} file {value!r} does not exist")
    if need_handeye and args.camera != "twin" and args.handeye is None:
        raise ConfigError(f"--camera {args.camera} needs --handeye FILE: where the camera sits on the flange")
    return HardwareOptions(
        arm=args.arm,
        camera=args.camera,
        handeye=Path(args.handeye).expanduser() if args.handeye else None,
        markers=Path(args.markers).expanduser() if args.markers else None,
        intrinsics=Path(args.intrinsics).expanduser() if args.intrinsics else None,
        safety=Safety(workspace=workspace, speed=args.speed, dry_run=args.dry_run),
        realtime=args.realtime,
    )


def preview_image(preview: MotionPreview):
    """The last view with the planned camera path (green), the target (red cross; an arrow towards
    it when it lies outside the view) and a caption, drawn on it; BGR, for OpenCV."""
    import cv2
    import numpy as np

    from apvlm.core.geometry import invert_transform
    from apvlm.perception.camera import project_points

    obs = preview.observation
    if obs is None:
        return None
    image = np.ascontiguousarray(obs.rgb[:, :, ::-1])  # BGR for OpenCV
    target = preview.T_base_target[:3, 3]
    points = np.vstack([preview.camera_path, target[None]])
    pixels, _in_front, visible = project_points(points, obs.T_base_cam, obs.intrinsics)
    path = [tuple(int(v) for v in p) for p, ok in zip(pixels[:-1], visible[:-1]) if ok]
    for a, b in itertools.pairwise(path):
        cv2.line(image, a, b, (0, 200, 0), 2, cv2.LINE_AA)
    if visible[-1]:
        cv2.drawMarker(image, tuple(int(v) for v in pixels[-1]), (0, 0, 255), cv2.MARKER_TILTED_CROSS, 24, 3)
    else:  # point from the image centre towards where the target lies
        p_cam = (invert_transform(obs.T_base_cam) @ np.append(target, 1.0))[:3]
        direction = p_cam[:2] / max(float(np.linalg.norm(p_cam[:2])), 1e-9)
        centre = np.array([obs.intrinsics.width / 2, obs.intrinsics.height / 2])
        tip = centre + 0.4 * min(obs.intrinsics.width, obs.intrinsics.height) * direction
        cv2.arrowedLine(
            image, tuple(int(v) for v in centre), tuple(int(v) for v in tip), (0, 0, 255), 3, cv2.LINE_AA, tipLength=0.2
        )
    caption = f"target {np.round(target, 3).tolist()} m{'' if visible[-1] else ' (outside this view)'}"
    caption += f", camera path {preview.length:.2f} m"
    (w, h), _ = cv2.getTextSize(caption, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
    cv2.rectangle(image, (0, 0), (w + 12, h + 12), (0, 0, 0), -1)
    cv2.putText(image, caption, (6, h + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return image


CONFIRM_ANSWERS = {"": "move", "s": "skip", "skip": "skip", "q": "stop", "quit": "stop", "stop": "stop"}
"""What the --confirm prompt accepts; anything else is asked again, and only an empty line moves the arm."""


def confirm_prompt(folder: Path, *, dry_run: bool = False) -> Confirm:
    """Before each motion: write the view with the planned path to ``FOLDER.confirm.png`` beside
    the episode folder (which exists only once the episode is complete), print the target, and
    wait for Enter (move), ``s`` (skip this motion) or ``q`` (stop the episode); any other answer
    asks again, and the end of input stops. A preview that cannot be written is said so."""
    import numpy as np

    from apvlm.core.files import write_image

    count = [0]

    def confirm(preview: MotionPreview):
        count[0] += 1
        image = preview_image(preview)
        shown = ""
        if image is not None:
            path = folder.parent / f"{folder.name}.confirm.png"
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                write_image(path, image)
                shown = f", shown in {path}"
            except OSError as error:
                shown = f" (no preview: {path} cannot be written: {error.strerror or error})"
        target = np.round(preview.T_base_target[:3, 3], 3).tolist()
        print(
            printable(
                f"motion {count[0]}: camera to {target} m, {preview.length:.2f} m of camera path, "
                f"{len(preview.waypoints)} waypoints{shown}"
            )
        )
        if dry_run:
            return "move"  # a dry run moves the twin only
        while True:
            try:
                answer = input("  Enter: move   s: skip this motion   q: stop the episode > ").strip().lower()
            except EOFError:  # no one at the keyboard: nothing moves
                print()
                return "stop"
            if answer in CONFIRM_ANSWERS:
                return CONFIRM_ANSWERS[answer]
            print(printable(f"  {answer!r} is not an answer: press Enter to move, s to skip, q to stop"))

    return confirm


def _cmd_robot_check(args: argparse.Namespace) -> int:
    from apvlm.app.robot_check import TWIN_TOLERANCE_DEG, TWIN_TOLERANCE_MM, robot_check
    from apvlm.app.worlds import default_robot
    from apvlm.core.scene import load_scene

    options = hardware_options(args)
    assert options is not None  # --arm is required here
    robot = args.robot or default_robot(options.arm)
    dry = " (dry run: the arm does not move)" if options.safety.dry_run else ""
    print(printable(f"apvlm robot check: {options.arm}, twin {robot}, camera {options.camera}{dry}"))
    scene = load_scene(args.scene) if args.scene else None
    shown = args.confirm or options.safety.dry_run
    confirm = confirm_prompt(Path(args.out), dry_run=options.safety.dry_run) if shown else None
    report = robot_check(options, robot, scene=scene, confirm=confirm)
    for name, version in report.versions.items():
        print(printable(f"  {name}: {version}"))
    print(f"  joints [rad]: {[round(float(q), 4) for q in report.joints]}")
    agreement = report.twin_agreement
    print(f"  flange vs the {robot} twin at the same joints: {agreement.mm:.2f} mm, {agreement.deg:.3f} deg")
    for what, reason, error in report.moves:
        if reason is not None:
            print(printable(f"  camera {what}: refused ({reason})"))
        else:
            assert error is not None
            print(
                f"  camera {what}: {'planned' if dry else 'arrived'} {error.mm:.2f} mm, {error.deg:.3f} deg from the target"
            )
    if not report.twin_agrees:
        print(
            f"apvlm robot check: the arm's flange and the {robot} twin disagree by more than "
            f"{TWIN_TOLERANCE_MM} mm or {TWIN_TOLERANCE_DEG} deg: is --robot the model of this arm?",
            file=sys.stderr,
        )
        return ExitCode.ROBOT_CHECK_FAILED
    if not report.ok:
        print("apvlm robot check: a motion was refused (see above)", file=sys.stderr)
        return ExitCode.ROBOT_CHECK_FAILED
    return ExitCode.OK


def add_robot_arguments(robot: argparse.ArgumentParser, robots: tuple[str, ...]) -> None:
    """Add ``check`` to the parser of ``apvlm robot``."""
    robot_sub = robot.add_subparsers(dest="robot_command", required=True)
    check = robot_sub.add_parser("check", help="connect, print versions, move the camera 2 cm up and back")
    check.add_argument("--robot", choices=robots, help="the arm's twin model (default: fr3 for franky, ur5e for ur)")
    check.add_argument("--scene", help="scene file whose objects are obstacles for the twin (default: mug_inclined)")
    check.add_argument("--out", default="runs/robot_check", help="where --confirm writes its preview")
    add_hardware_arguments(check, arm_required=True)
    check.set_defaults(func=_cmd_robot_check)

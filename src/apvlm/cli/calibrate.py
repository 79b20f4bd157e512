"""``apvlm calibrate``: intrinsics from ChArUco pictures, the hand-eye transform, the board to print.

``apvlm calibrate intrinsics FOLDER_OR_VIDEO --out FILE [--squares 7x5 --square-mm 40 --marker-mm 30 --dictionary D]``
``apvlm calibrate handeye --arm DRIVER:HOST --scene S [--robot R --poses FILE --camera C --handeye GUESS
--markers FILE --intrinsics FILE --speed F --workspace BOX --confirm --dry-run] --out FILE`` (the options of
:func:`apvlm.cli.hardware.add_hardware_arguments`; ``--camera`` defaults to ``realsense`` here)
``apvlm calibrate teach --arm DRIVER:HOST [--robot R --scene S --camera C --handeye GUESS --markers FILE] --poses FILE``
(record camera poses of the arm moved by hand, for ``calibrate handeye --poses``; the arm is never commanded)
``apvlm calibrate board --out board.png [--dpi 300]``

Wire it with ``add_calibrate_arguments(parser)`` in :mod:`apvlm.cli.main`.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from apvlm.cli.hardware import add_hardware_arguments, confirm_prompt, hardware_options
from apvlm.cli.terminal_text import printable
from apvlm.core.errors import ConfigError

if TYPE_CHECKING:
    from apvlm.app.worlds import HardwareOptions

__all__ = [
    "add_calibrate_arguments",
    "intrinsics_command",
    "handeye_command",
    "teach_command",
    "board_command",
    "board_spec",
]

HANDEYE_CAMERA = "realsense"
"""``calibrate handeye``'s default ``--camera``: a real camera (the shared default, ``twin``, would
only give back the twin's own mount)."""

WorldFactory = Callable[[argparse.Namespace], Any]
"""Builds the world ``calibrate handeye`` drives (or ``calibrate teach`` reads) from its arguments
(a :class:`~apvlm.world.real.handeye.FlangeWorld`)."""

TEACH_SCENE = "mug_inclined"
"""``calibrate teach``'s default ``--scene``: the twin's obstacles matter little when nothing is planned."""

TEACH_ANSWERS = {"": "record", "q": "finish", "quit": "finish"}
"""What ``calibrate teach``'s prompt accepts; anything else is asked again."""


def _add_board_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--squares", default="7x5", help="chessboard squares across x down (default 7x5)")
    parser.add_argument("--square-mm", type=float, default=40.0, help="printed square side [mm] (default 40)")
    parser.add_argument("--marker-mm", type=float, default=30.0, help="printed marker side [mm] (default 30)")
    parser.add_argument("--dictionary", default="DICT_4X4_50", help="ArUco dictionary (default DICT_4X4_50)")
    parser.add_argument("--legacy", action="store_true", help="the pre-4.6 OpenCV / calib.io pattern")


def board_spec(args: argparse.Namespace):
    """The :class:`~apvlm.perception.charuco.CharucoSpec` of the board arguments."""
    from apvlm.perception.charuco import CharucoSpec

    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", args.squares)
    if match is None:
        raise ConfigError(f"--squares must be COLSxROWS such as 7x5, got {args.squares!r}")
    return CharucoSpec(
        squares_x=int(match.group(1)),
        squares_y=int(match.group(2)),
        square_m=args.square_mm / 1000.0,
        marker_m=args.marker_mm / 1000.0,
        dictionary=args.dictionary,
        legacy=args.legacy,
    )


def add_calibrate_arguments(calibrate: argparse.ArgumentParser) -> None:
    """Add ``intrinsics|handeye|teach|board`` to the parser of ``apvlm calibrate``."""
    sub = calibrate.add_subparsers(dest="calibrate_command", required=True)

    intrinsics = sub.add_parser("intrinsics", help="camera intrinsics from pictures (or a video) of a ChArUco board")
    intrinsics.add_argument("source", help="a folder of pictures or a video file")
    intrinsics.add_argument("--out", required=True, help="the intrinsics file to write (.toml)")
    _add_board_arguments(intrinsics)
    intrinsics.add_argument(
        "--dist", type=int, choices=[0, 4, 5, 8], default=5, help="distortion coefficients to fit (default 5)"
    )
    intrinsics.add_argument("--max-frames", type=int, default=60, help="frames taken from a video (default 60)")
    intrinsics.set_defaults(func=intrinsics_command)

    handeye = sub.add_parser("handeye", help="the camera's pose on the flange, from views of the table's markers")
    handeye.add_argument("--robot", help="the arm's twin model (default: fr3 for franky, ur5e for ur)")
    handeye.add_argument("--scene", required=True, help="scene file of what is on the table (for collision checks)")
    handeye.add_argument("--poses", help="taught camera poses (TOML/JSON list 'poses' of 4x4); default: generated")
    handeye.add_argument("--n-poses", type=int, default=15, help="generated poses (default 15)")
    handeye.add_argument("--distance", type=float, default=0.8, help="camera distance from the layout centre [m]")
    handeye.add_argument("--settle", type=float, default=0.5, help="wait before each picture [s] (default 0.5)")
    handeye.add_argument("--out", required=True, help="the hand-eye file to write (TOML, or .json)")
    add_hardware_arguments(
        handeye,
        arm_required=True,
        camera=HANDEYE_CAMERA,
        handeye_help="an earlier hand-eye file: the starting guess that aims the camera at the poses "
        "(default: the twin model's nominal mount)",
    )
    handeye.set_defaults(func=handeye_command)

    teach = sub.add_parser(
        "teach",
        help="record camera poses for `calibrate handeye --poses` while you move the arm by hand (it is never commanded)",
    )
    teach.add_argument("--robot", help="the arm's twin model (default: fr3 for franky, ur5e for ur)")
    teach.add_argument("--scene", default=TEACH_SCENE, help=f"scene file of the table (default {TEACH_SCENE})")
    teach.add_argument(
        "--poses", required=True, help="the poses file to append to (TOML, or .json); its earlier poses are kept"
    )
    add_hardware_arguments(
        teach,
        arm_required=True,
        camera=HANDEYE_CAMERA,
        handeye_help="an earlier hand-eye file: the guess that turns flange readings into the camera poses "
        "recorded (default: the twin model's nominal mount); use the same one for `calibrate handeye`",
    )
    teach.set_defaults(func=teach_command)

    board = sub.add_parser("board", help="write a ChArUco board image to print")
    board.add_argument("--out", required=True, help="image file (PNG)")
    board.add_argument("--dpi", type=float, default=300.0, help="printer resolution (default 300)")
    _add_board_arguments(board)
    board.set_defaults(func=board_command)


def intrinsics_command(args: argparse.Namespace, *, out: TextIO | None = None) -> int:
    """``apvlm calibrate intrinsics``: fit, write the file, print the result."""
    from apvlm.app.calibrate import calibrate_intrinsics_from

    out = out if out is not None else sys.stdout
    if Path(args.out).suffix.lower() != ".toml":  # checked before the calibration, not after it
        raise ConfigError(f"--out {args.out}: intrinsics files are TOML: name the file .toml")
    result = calibrate_intrinsics_from(
        args.source, board_spec(args), out=args.out, dist_coeffs=args.dist, max_frames=args.max_frames
    )
    k = result.intrinsics
    skipped = len(result.calibration.skipped)
    print(f"{result.calibration.n_used} of {result.n_images} images used ({skipped} without enough corners)", file=out)
    print(f"fx {k.fx:.2f}  fy {k.fy:.2f}  cx {k.cx:.2f}  cy {k.cy:.2f}  ({k.width}x{k.height} px)", file=out)
    print("dist " + " ".join(f"{d:.5f}" for d in k.dist), file=out)
    print(f"RMS reprojection error {result.calibration.rms_px:.3f} px", file=out)
    print(printable(f"intrinsics: {result.out}"), file=out)
    return 0


def _real_world(args: argparse.Namespace, options: HardwareOptions, *, moves: bool = True) -> Any:
    """The real world of the ``calibrate handeye`` (or, ``moves=False``, ``calibrate teach``)
    arguments, through the app's factory."""
    from apvlm.app.worlds import make_real_world
    from apvlm.core.scene import load_scene

    confirm = None
    if moves and (args.confirm or options.safety.dry_run):  # the preview is written beside the hand-eye file
        confirm = confirm_prompt(Path(args.out).expanduser().parent, dry_run=options.safety.dry_run)
    if not moves:  # teaching reads the arm only: a UR is opened without ur_rtde's control script
        options = dataclasses.replace(options, read_only=True)
    return make_real_world(load_scene(args.scene), _robot(args), options, confirm=confirm)


def _robot(args: argparse.Namespace) -> str:
    """``--robot``, or the driver's default twin model."""
    from apvlm.app.worlds import default_robot

    return args.robot or default_robot(args.arm)


def handeye_command(
    args: argparse.Namespace, *, make_world: WorldFactory | None = None, out: TextIO | None = None
) -> int:
    """``apvlm calibrate handeye``: drive the arm through the poses, solve, write, print the report.

    Args:
        args: The parsed arguments.
        make_world: Builds the world from ``args`` (default: the real arm of the hardware
            options via :func:`apvlm.app.worlds.make_real_world`); tests pass a simulated one.
        out: Where to print (default stdout).

    With ``--dry-run`` the poses are planned and shown in the twin and nothing is solved or written.

    Raises:
        ConfigError: A bad option (checked before any world is built).
    """
    from apvlm.app.calibrate import calibrate_handeye, default_handeye_poses
    from apvlm.world.real.handeye import HandEyeSample, load_poses

    out = out if out is not None else sys.stdout
    options = hardware_options(args, need_handeye=False)  # the hand-eye file is only a starting guess here
    assert options is not None  # --arm is required
    world = make_world(args) if make_world is not None else _real_world(args, options)
    try:
        if args.poses:
            poses = load_poses(args.poses)
        else:
            poses = default_handeye_poses(world, args.n_poses, distance=args.distance)
        if options.safety.dry_run:
            return _rehearse(world, poses, out)
        print(f"{len(poses)} poses; the arm moves to each (Ctrl-C stops it)", file=out)

        def progress(index: int, item: object) -> None:
            if isinstance(item, HandEyeSample):
                detail = f"{item.n_markers} markers, {item.reprojection_px:.2f} px"
            else:
                detail = f"skipped: {getattr(item, 'reason', '')}"
            print(printable(f"  pose {index + 1}/{len(poses)}: {detail}"), file=out, flush=True)

        report = calibrate_handeye(
            world,
            poses,
            args.out,
            robot=_robot(args),
            driver=options.driver,
            camera=options.camera,
            settle_s=args.settle,
            on_pose=progress,
        )
    finally:
        close = getattr(world, "close", None)
        if close is not None:
            close()
    print(f"{'method':12s} {'spread mm':>10s} {'spread deg':>11s} {'max mm':>8s} {'max deg':>8s}", file=out)
    for r in report.results:
        mark = "*" if r.method == report.handeye.method else " "
        if r.T_flange_cam is None:
            print(printable(f"{mark}{r.method:11s} failed: {r.error}"), file=out)
        else:
            print(
                f"{mark}{r.method:11s} {r.translation_mm:10.2f} {r.rotation_deg:11.3f} "
                f"{r.max_translation_mm:8.2f} {r.max_rotation_deg:8.3f}",
                file=out,
            )
    T = report.handeye.T_flange_cam
    print(f"chosen: {report.handeye.method}, {len(report.samples)} poses used, {len(report.skipped)} skipped", file=out)
    print(f"camera in the flange frame: {np.round(1000.0 * T[:3, 3], 1).tolist()} mm", file=out)
    print(
        f"the layout lies {report.layout_offset_mm:.1f} mm / {report.layout_offset_deg:.2f} deg from its file's place",
        file=out,
    )
    print(printable(f"hand-eye: {report.out}"), file=out)
    return 0


def teach_command(
    args: argparse.Namespace, *, make_world: WorldFactory | None = None, out: TextIO | None = None
) -> int:
    """``apvlm calibrate teach``: record camera poses while the user moves the arm by hand.

    At each Enter the current camera pose (the measured flange with the ``--handeye`` guess,
    as ``calibrate handeye --poses`` will aim it) is appended to ``--poses``, which is rewritten
    atomically, and the markers in view are counted; ``q`` or the end of input finishes. The
    arm is never commanded: guiding it (Franka guiding mode, UR freedrive) is done on the robot.

    Args:
        args: The parsed arguments.
        make_world: Builds the world from ``args`` (default: the real arm of the hardware
            options via :func:`apvlm.app.worlds.make_real_world`); tests pass a simulated one.
        out: Where to print (default stdout).

    Raises:
        ConfigError: A bad option, or a ``--poses`` file that exists but is not a poses file
            (checked before any world is built).
    """
    from apvlm.app.calibrate import PoseTeacher

    out = out if out is not None else sys.stdout
    options = hardware_options(args, need_handeye=False)
    assert options is not None  # --arm is required
    path = Path(args.poses).expanduser()
    if not path.parent.is_dir():
        raise ConfigError(f"--poses {args.poses}: the folder {path.parent} does not exist")
    if path.exists():
        from apvlm.world.real.handeye import load_poses

        load_poses(path)  # a bad file is refused before connecting
    world = make_world(args) if make_world is not None else _real_world(args, options, moves=False)
    try:
        teacher = PoseTeacher(world, path)
        kept = f"; {teacher.n_earlier} earlier poses kept" if teacher.n_earlier else ""
        print(printable(f"teaching hand-eye poses into {path}{kept}; the arm is not commanded"), file=out)
        print(
            "move the arm by hand (Franka: guiding mode; UR: freedrive) so the camera "
            "sees the table's markers from another side and angle; hold it still, then press Enter",
            file=out,
            flush=True,
        )
        while True:
            try:
                answer = input(f"  pose {len(teacher.poses) + 1}: Enter: record   q: finish > ").strip().lower()
            except EOFError:
                print(file=out)
                break
            if answer not in TEACH_ANSWERS:
                print(
                    printable(f"  {answer!r} is not an answer: press Enter to record the pose, q to finish"), file=out
                )
                continue
            if TEACH_ANSWERS[answer] == "finish":
                break
            taught = teacher.record()
            position = np.round(taught.T_base_cam[:3, 3], 3).tolist()
            if taught.n_markers:
                seen = f"{taught.n_markers} markers in view ({taught.reprojection_px:.2f} px)"
            else:
                seen = f"fewer than {teacher.min_markers} markers in view: calibrate handeye will skip it"
            print(f"  pose {len(teacher.poses)} recorded: camera at {position} m, {seen}", file=out, flush=True)
    finally:
        close = getattr(world, "close", None)
        if close is not None:
            close()
    new = len(teacher.poses) - teacher.n_earlier
    print(printable(f"{new} poses recorded, {len(teacher.poses)} in {path}"), file=out)
    if teacher.poses:
        print(
            printable(f"next: apvlm calibrate handeye --poses {path} (with the same --arm, --handeye, --markers)"),
            file=out,
        )
    return 0


def _rehearse(world: Any, poses: list[np.ndarray], out: TextIO) -> int:
    """``--dry-run``: move the twin (not the arm) through ``poses``, saying which it can reach."""
    print(f"{len(poses)} poses; dry run: the twin moves, the arm does not", file=out)
    reached = 0
    for index, T in enumerate(poses):
        motion = world.move_camera(np.asarray(T, dtype=float))
        reached += bool(motion.ok)
        detail = "reachable" if motion.ok else f"refused: {motion.reason}"
        print(printable(f"  pose {index + 1}/{len(poses)}: {detail}"), file=out, flush=True)
    print(f"dry run: {reached} of {len(poses)} poses reachable; no hand-eye file written", file=out)
    return 0


def board_command(args: argparse.Namespace, *, out: TextIO | None = None) -> int:
    """``apvlm calibrate board``: write the board image to print."""
    import cv2

    from apvlm.perception.charuco import board_image

    out = out if out is not None else sys.stdout
    spec = board_spec(args)
    image = board_image(spec, dpi=args.dpi)
    if not cv2.imwrite(args.out, image):
        raise ConfigError(f"{args.out}: cannot write the image (use a .png name in an existing folder)")
    width_m, height_m = spec.size_m
    print(
        printable(
            f"board: {args.out} ({image.shape[1]}x{image.shape[0]} px); print at {args.dpi:g} dpi, 100 % scale: "
            f"{1000 * width_m:.0f} x {1000 * height_m:.0f} mm of squares; measure a square and pass --square-mm"
        ),
        file=out,
    )
    return 0

"""The ``apvlm`` command.

Library code raises :class:`~apvlm.errors.ApvlmError`; this module is the only place that turns
errors into one line on stderr and an exit code (2 for usage, configuration or environment
errors).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from apvlm.errors import ApvlmError

__all__ = ["main"]


def _cmd_scenes(args: argparse.Namespace) -> int:
    from apvlm.scene import load_scene, packaged_scenes

    if args.check:
        scene = load_scene(args.check)
        print(f"{args.check}: ok ({scene.name}: {len(scene.objects)} objects, target {scene.target.name!r})")
        return 0
    for name in packaged_scenes():
        scene = load_scene(name)
        print(f"{name:20s} {scene.query:28s} {scene.description}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from apvlm.demo import render_scenes

    out = Path(args.out)
    for line in render_scenes(out, robot=args.robot):
        print(line)
    print(f"images written under {out.resolve()}")
    return 0


def _parser() -> argparse.ArgumentParser:
    from apvlm import __version__

    parser = argparse.ArgumentParser(prog="apvlm", description="AP-VLM: scene exploration by vision-language models")
    parser.add_argument("--version", action="version", version=f"apvlm {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    scenes = sub.add_parser("scenes", help="list the packaged scenes, or validate a scene file")
    scenes.add_argument("--check", metavar="FILE", help="validate this scene file (or packaged name)")
    scenes.set_defaults(func=_cmd_scenes)

    from apvlm.overlay_cli import add_overlay_parser

    add_overlay_parser(sub)

    demo = sub.add_parser("demo", help="render the paper's scenes from the home and goal views")
    demo.add_argument("--robot", choices=["panda", "ur5e"], default="panda")
    demo.add_argument("--out", default="runs/demo", help="output folder (default: runs/demo)")
    demo.set_defaults(func=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``apvlm`` console script."""
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except ApvlmError as error:
        print(f"apvlm: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("apvlm: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

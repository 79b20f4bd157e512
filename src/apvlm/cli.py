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
    if args.render:
        from apvlm.demo import render_scenes

        for line in render_scenes(Path(args.render), robot=args.robot):
            print(line)
        print(f"images written under {Path(args.render).resolve()}")
        return 0
    for name in packaged_scenes():
        scene = load_scene(name)
        print(f"{name:20s} {scene.query:28s} {scene.description}")
    return 0


def _agent_config(args: argparse.Namespace):
    from apvlm.agent import AgentConfig

    return AgentConfig(
        action_space=args.action_space,
        mode=args.mode,
        max_iterations=args.max_iterations,
        confidence_threshold=args.confidence,
        on_refused=args.on_refused,
    )


def _cmd_run(args: argparse.Namespace) -> int:
    from apvlm.run import RunOptions, run_one

    options = RunOptions(
        scene=args.scene,
        robot=args.robot,
        vlm=args.vlm,
        seed=args.seed,
        agent=_agent_config(args),
        out=Path(args.out) if args.out else Path("runs") / f"{Path(args.scene).stem}_{args.action_space}_{args.seed}",
        base_url=args.base_url,
    )
    run_one(options)
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from apvlm.agent import AgentConfig
    from apvlm.run import RunOptions, run_one

    print("apvlm demo: one AP-VLM episode on the inclined-mug scene (Exp1 Scene 2), 3Dx action space,\n"
          "driven by the ground-truth oracle (an upper bound that reads the simulator; no API key needed).\n")
    run_one(RunOptions(scene="mug_inclined", robot=args.robot, vlm="oracle", seed=0,
                       agent=AgentConfig(action_space="3Dx"), out=Path(args.out)))
    print(f"views and overlays: {Path(args.out).resolve()}/step_*_view.png, step_*_overlay.png")
    return 0


def _add_agent_arguments(parser: argparse.ArgumentParser) -> None:
    from apvlm.actions import ACTION_SPACES

    parser.add_argument("--action-space", default="3Dx", choices=list(ACTION_SPACES), help="default 3Dx")
    parser.add_argument("--mode", default="two-call", choices=["two-call", "one-call"])
    parser.add_argument("--max-iterations", type=int, default=10)
    parser.add_argument("--confidence", type=float, default=0.7, help="answer threshold (default 0.7)")
    parser.add_argument("--on-refused", default="reask", choices=["reask", "nearest"],
                        help="what to do with an invalid or unreachable action")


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

    scenes.add_argument("--render", metavar="DIR", help="render every scene from home, goal and the side")
    scenes.add_argument("--robot", choices=["panda", "ur5e"], default="panda")

    run = sub.add_parser("run", help="run one episode")
    run.add_argument("--scene", required=True, help="packaged scene name or TOML file")
    run.add_argument("--robot", choices=["panda", "ur5e"], default="panda")
    run.add_argument("--vlm", default="oracle", help="oracle, random, human, replay:DIR, openai:MODEL, "
                     "anthropic:MODEL, gemini:MODEL, ollama:MODEL, openai-compatible:MODEL (default oracle)")
    run.add_argument("--base-url", help="API root for openai-compatible (and to override a provider's)")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--out", help="episode folder (default runs/<scene>_<space>_<seed>)")
    _add_agent_arguments(run)
    run.set_defaults(func=_cmd_run)

    demo = sub.add_parser("demo", help="one oracle episode on the inclined-mug scene, no API key needed")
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

"""The ``apvlm`` command.

Library code raises :class:`~apvlm.core.errors.ApvlmError`; this module is the only place that turns
errors into one line on stderr and an exit code (:class:`~apvlm.cli.exit_codes.ExitCode`). Every
line holding outside text (messages, file names, scene fields) is printed through
:func:`~apvlm.cli.terminal_text.printable`.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path

from apvlm.cli.exit_codes import ExitCode
from apvlm.cli.terminal_text import printable
from apvlm.core.errors import ApvlmError, ConfigError, WorldHalted

# typing.TYPE_CHECKING without importing typing (6 ms of `apvlm --help`, which needs nothing of
# it); math, signal and threading are imported where they are used, after the arguments parse
TYPE_CHECKING = False
if TYPE_CHECKING:
    from typing import Any

    from apvlm.app.run import EpisodeRun, RunOptions
    from apvlm.episode.limits import EpisodeLimits
    from apvlm.episode.loop import Episode

__all__ = ["main"]


def _cmd_scenes(args: argparse.Namespace) -> int:
    from apvlm.core.scene import load_scene, packaged_scenes

    if args.check:
        scene = load_scene(args.check)
        print(printable(f"{args.check}: ok ({scene.name}: {len(scene.objects)} objects, target {scene.target.name!r})"))
        return 0
    if args.generate is not None:
        return _generate_scenes(args)
    if args.render:
        from apvlm.app.scene_renders import render_scenes, render_set

        out = Path(args.render)
        lines = render_set(out, args.set, robot=args.robot) if args.set else render_scenes(out, robot=args.robot)
        for line in lines:
            print(printable(line))
        print(printable(f"images written under {out.resolve()}"))
        return 0
    if args.set:
        from apvlm.core.bench_sets import set_scenes

        for name in set_scenes(args.set):
            scene = load_scene(name)
            print(printable(f"{name:24s} {scene.tier or '-':6s} {scene.query}"))
        return 0
    for name in packaged_scenes():
        scene = load_scene(name)
        print(printable(f"{name:20s} {scene.query:28s} {scene.description}"))
    return 0


def _generate_scenes(args: argparse.Namespace) -> int:
    from apvlm.app.scene_generator import generate_scenes
    from apvlm.cli.generation_bar import GenerationBar

    if not args.out or not args.tier:
        raise ConfigError("--generate N needs --tier easy|medium|hard and --out DIR")
    out = Path(args.out)
    with GenerationBar(enabled=not args.no_progress) as bar:
        made = generate_scenes(
            args.generate, seed=args.seed, tier=args.tier, out=out, overwrite=args.overwrite, on_progress=bar.show
        )
    print(printable(f"apvlm scenes: wrote {len(made.paths)} {args.tier} scene(s) (seed {args.seed}) into {out}"))
    rejected = sum(made.rejected.values())
    print(printable(f"apvlm scenes: rejected {rejected} candidate(s){':' if rejected else ''}"))
    for reason, n in sorted(made.rejected.items(), key=lambda r: (-r[1], r[0])):
        print(printable(f"  {n} {reason}"))
    print(printable(f"apvlm scenes: digests of every scene file in {out} in {made.manifest}"))
    return 0


def _agent_flags(args: argparse.Namespace) -> dict[str, Any]:
    """The agent settings given on the command line: every flag whose ``dest`` is a field of
    :class:`~apvlm.episode.loop.AgentConfig` and that was given (the flags default to None)."""
    import dataclasses

    from apvlm.episode.loop import AgentConfig

    given = {f.name: getattr(args, f.name, None) for f in dataclasses.fields(AgentConfig)}
    return {name: value for name, value in given.items() if value is not None}


def _agent_config(args: argparse.Namespace):
    """The loop settings of the command line over the defaults (``--action-space`` sets the method)."""
    from apvlm.episode.loop import AgentConfig

    return AgentConfig.from_settings(_agent_flags(args), where="command line")


def _default_run_folder(args: argparse.Namespace) -> str:
    vlm = re.sub(r"[^A-Za-z0-9._-]+", "-", args.vlm).strip("-")
    return f"{Path(args.scene).stem}_{args.robot}_{args.action_space}_{vlm}_s{args.seed}"


def _run_episode(options: RunOptions, *, confirm=None) -> EpisodeRun:
    """Run one episode, printing its header, each step and its summary."""
    from apvlm.app.run import run_one
    from apvlm.cli.episode_output import cache_warning, header, step_printer, summary

    run = run_one(
        options,
        on_start=lambda scene: print(header(scene, options)),
        on_step=step_printer(sys.stdout),
        confirm=confirm,
    )
    print(summary(run, spec=options.vlm))
    print(printable(f"record: {run.path}"))
    warning = cache_warning(run)
    if warning is not None:
        print(printable(f"apvlm: warning: {warning}"), file=sys.stderr)
    from apvlm.episode.limits import DEADLINE, VLM_UNAVAILABLE

    episode = run.episode
    if episode.termination == "halted":
        print(printable(f"apvlm: the arm halted: {episode.steps[-1].attempts[-1]}"), file=sys.stderr)
    elif episode.termination in (DEADLINE, VLM_UNAVAILABLE):
        print(printable(f"apvlm: episode ended early: {episode.steps[-1].attempts[-1]}"), file=sys.stderr)
    elif _every_call_failed(episode):
        calls = [c for s in episode.steps for c in s.calls]
        print(
            printable(
                f"apvlm: every one of the {len(calls)} VLM call(s) failed "
                f"(last: {calls[-1].outcome}: {calls[-1].error})"
            ),
            file=sys.stderr,
        )
    return run


def _every_call_failed(episode: Episode) -> bool:
    """Whether the episode made VLM calls and none gave a usable reply."""
    calls = [c for s in episode.steps for c in s.calls]
    return bool(calls) and not any(c.ok for c in calls)


def _run_exit_code(episode: Episode) -> ExitCode:
    """What ``apvlm run`` exits with after a recorded episode (README, "Exit codes")."""
    from apvlm.episode.limits import DEADLINE, VLM_UNAVAILABLE

    if episode.termination == "halted":
        return ExitCode.HALTED
    if episode.termination == DEADLINE:
        return ExitCode.DEADLINE
    if episode.termination == VLM_UNAVAILABLE or _every_call_failed(episode):
        return ExitCode.VLM_UNAVAILABLE
    return ExitCode.OK


def _cmd_run(args: argparse.Namespace) -> int:
    from apvlm.app.run import RunOptions
    from apvlm.app.worlds import default_robot
    from apvlm.cli.hardware import confirm_prompt, hardware_options

    hardware = hardware_options(args)
    args.robot = args.robot or default_robot(args.arm)
    options = RunOptions(
        scene=args.scene,
        robot=args.robot,
        method=args.action_space,
        vlm=args.vlm,
        seed=args.seed,
        agent=_agent_config(args),
        out=Path(args.out) if args.out else Path("runs") / _default_run_folder(args),
        overwrite=args.overwrite,
        llm=args.llm,
        client_options=tuple(sorted(_client_options(args).items())),
        limits=_limits(args),
        hardware=hardware,
    )
    confirm = None
    if hardware is not None and (args.confirm or hardware.safety.dry_run):
        confirm = confirm_prompt(options.out, dry_run=hardware.safety.dry_run)
    run = _run_episode(options, confirm=confirm)
    from apvlm.app.worlds import release_worlds

    release_worlds()  # the episode page needs no world, and would raise the run's peak memory
    _look(run.path.parent, video=args.video, fps=args.video_fps, rerun=args.rerun)
    return _run_exit_code(run.episode)


def _look(folder: Path, *, video: bool = False, fps: int = 15, rerun: bool = False) -> None:
    """Write the episode page (and the video and rerun recording when asked) of an episode folder."""
    from apvlm.viewer import write_episode_page

    print(printable(f"page: {write_episode_page(folder)}"))
    if video:
        from apvlm.viewer.video import render_episode_video

        result = render_episode_video(folder, fps=fps)
        print(printable(f"video: {result.path} ({result.frames} frames at {result.fps} fps)"))
    if rerun:
        from apvlm.viewer.rerun_export import write_rerun_recording

        print(printable(f"rerun recording: {write_rerun_recording(folder)}"))


def _cmd_demo(args: argparse.Namespace) -> int:
    from apvlm.app.run import RunOptions

    print(
        "apvlm demo: one AP-VLM episode on the inclined-mug scene (Exp1 Scene 2), 3Dx action space,\n"
        "driven by the ground-truth oracle (an upper bound that reads the simulator; no API key needed).\n"
    )
    run = _run_episode(
        RunOptions(
            scene="mug_inclined",
            robot=args.robot,
            method="3Dx",
            vlm="oracle",
            seed=0,
            out=Path(args.out),
            overwrite=args.overwrite,
        )
    )
    print(printable(f"views and overlays: {Path(args.out).resolve()}/step_*_view.png, step_*_overlay.png"))
    _look(Path(args.out))
    return _run_exit_code(run.episode)


ORACLE_NOTICE = (
    "apvlm eval: no --vlm given, so --protocol {protocol} runs the ground-truth oracle (an upper bound that reads "
    "the simulator), not the paper's GPT-4o run; choose a model with --vlm, e.g. --vlm openai:gpt-4o"
)
"""What ``apvlm eval --protocol`` prints on stderr when no ``--vlm`` is given."""
BENCH_NOTICE = (
    "apvlm eval: no --vlm given, so --protocol bench runs only its bounds, the ground-truth oracle and random; "
    "choose the model to measure with --vlm, e.g. --vlm openai:gpt-4o"
)
"""What ``apvlm eval --protocol bench`` prints instead: its bounds run, no model is measured."""


def _cmd_eval(args: argparse.Namespace) -> int:
    from apvlm.app.jobs import load_sweep_file, protocol_jobs
    from apvlm.app.report import write_report
    from apvlm.app.sweep import check_ray_address, run_sweep
    from apvlm.cli.sweep_bar import SweepBar

    if bool(args.protocol) == bool(args.sweep):
        raise ConfigError("give exactly one of --protocol and --sweep")
    agent = _agent_flags(args)
    mode = agent.pop("mode", None)
    if args.protocol:
        if not args.vlm:
            notice = BENCH_NOTICE if args.protocol == "bench" else ORACLE_NOTICE.format(protocol=args.protocol)
            print(notice, file=sys.stderr)
        jobs = protocol_jobs(
            args.protocol,
            vlm=args.vlm or "oracle",
            trials=args.trials,
            base_seed=args.base_seed,
            llm=args.llm,
            modes=[mode] if mode else ["two-call"],
            agent=agent,
            methods=args.methods,
        )
    else:
        spec = load_sweep_file(args.sweep)
        updates = {
            k: v
            for k, v in (
                ("vlms", [args.vlm] if args.vlm else None),
                ("methods", args.methods),
                ("trials", args.trials),
                ("llm", args.llm),
                ("modes", [mode] if mode else None),
                ("agent", {**spec.agent, **agent} if agent else None),
            )
            if v is not None
        }
        jobs = spec.model_copy(update=updates).jobs()
    options = _client_options(args)
    _check_sweep(jobs, options)
    if args.dry_run:
        from apvlm.app.estimate import estimate_cost
        from apvlm.records.results import RESULTS_FILE, ResultsFile

        done_keys = ResultsFile(Path(args.out) / RESULTS_FILE).done_keys()
        todo = [j for j in jobs if j.key not in done_keys]
        print(
            printable(f"apvlm eval --dry-run: {len(jobs)} episodes, {len(jobs) - len(todo)} already done in {args.out}")
        )
        history = max((j.agent_config().history_images for j in todo), default=0)
        if history:
            print(f"  the policy sees up to {history} earlier view(s) per call; the estimate counts their images")
        for e in estimate_cost(todo):
            cost = (
                "no price for this model (see apvlm.vlm.usage)"
                if e.low_usd is None
                else f"${e.low_usd:.2f} to ${e.high_usd:.2f}"
            )
            print(printable(f"  {e.vlm}: {e.episodes} episode(s) to run, estimated {cost}"))
        return 0
    if args.executor == "ray":
        check_ray_address(args.address)  # before anything is printed or locked
    print(printable(f"apvlm eval: {len(jobs)} episodes into {args.out} ({args.executor}, {args.workers} worker(s))"))
    with SweepBar(enabled=not args.no_progress) as bar:
        outcome = run_sweep(
            jobs,
            args.out,
            workers=args.workers,
            executor=args.executor,
            address=args.address,
            client_options=options,
            limits=_limits(args),
            budget_usd=args.budget_usd,
            on_progress=bar.show,
            log=lambda line: print(printable(f"apvlm eval: {line}"), file=sys.stderr),
        )
    done = outcome.skipped_done + outcome.finished
    print(
        printable(
            f"apvlm eval: {outcome.finished} episode(s) run now, {outcome.skipped_done} done before, "
            f"{outcome.failed} failed; {done} of {outcome.total} recorded in {outcome.results}"
        )
    )
    if done:
        from apvlm.viewer import write_sweep_page

        written = write_report(args.out, tlp=args.tlp, reference=args.reference)
        print(
            printable(
                f"apvlm eval: summary in {written['markdown']} and {written['csv']}"
                + (f", the benchmark table in {written['bench']}" if "bench" in written else "")
                + "; "
                f"browse it in {write_sweep_page(args.out, tlp=args.tlp, reference=args.reference)}"
            )
        )
    if outcome.stopped_by_provider or outcome.budget_unenforceable:
        return ExitCode.VLM_UNAVAILABLE  # run_sweep's log line said why and what to do
    if outcome.failed:
        print(
            printable(
                f"apvlm eval: {outcome.failed} episode(s) failed (see {Path(args.out) / 'errors.jsonl'}); "
                "rerun the same command to retry them"
            ),
            file=sys.stderr,
        )
        return ExitCode.FAILED_EPISODES
    return ExitCode.OK


def _check_sweep(jobs: list, options: dict[str, Any]) -> None:
    """Fail at start, with one line, on a bad scene or VLM rather than once per episode."""
    from apvlm.app.run import client_kwargs
    from apvlm.core.scene import load_scene
    from apvlm.methods.registry import REGISTRY
    from apvlm.vlm import make_client

    for scene in sorted({j.scene for j in jobs}):
        load_scene(scene)
    extra = dict(options)
    base_url = extra.pop("base_url", None)
    specs = {j.vlm for j in jobs} | {j.llm for j in jobs if j.llm}
    for spec in sorted(s for s in specs if REGISTRY.ground_truth(s) is None):
        make_client(spec, base_url=base_url, **client_kwargs(extra)).preflight()


def _cmd_report(args: argparse.Namespace) -> int:
    from apvlm.app.report import write_report
    from apvlm.records.episode import EPISODE_FILE
    from apvlm.records.results import RESULTS_FILE, ResultsFile
    from apvlm.viewer import write_sweep_page

    folder = Path(args.folder)
    if (folder / EPISODE_FILE).exists():  # one episode's folder
        _look(folder)
        return 0
    results = ResultsFile(folder / RESULTS_FILE)
    for reason in results.read().skipped:
        print(printable(f"apvlm report: warning: skipped {results.path} {reason}"), file=sys.stderr)
    written = write_report(folder, tlp=args.tlp, reference=args.reference)
    for kind in ("markdown", "csv", "latex", "bench"):
        if kind in written:
            print(printable(f"{kind}: {written[kind]}"))
    plots = written["plots"]  # typed Path | list[Path] like every entry; "plots" is the list
    for plot in plots if isinstance(plots, list) else [plots]:
        print(printable(f"plot: {plot}"))
    print(printable(f"page: {write_sweep_page(folder, tlp=args.tlp, reference=args.reference)}"))
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from apvlm.app.bench import main as bench_main

    print(bench_main())
    return 0


def _add_overwrite_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an episode already in --out, once the new one is complete (without it, such a folder is refused)",
    )


def _add_client_arguments(parser: argparse.ArgumentParser) -> None:
    from apvlm.vlm.client import DEFAULT_CALL_DEADLINE_S, DEFAULT_TIMEOUT_S

    parser.add_argument("--base-url", help="API root for openai-compatible servers (or to override a provider's)")
    parser.add_argument("--cache", metavar="DIR", help="cache VLM replies in DIR (a hit sends no request)")
    parser.add_argument("--cache-mode", choices=["read-write", "read-only"], default="read-write")
    parser.add_argument("--prices", metavar="FILE", help="price table (TOML/JSON) over the built-in one")
    parser.add_argument(
        "--temperature",
        type=_temperature,
        metavar="T",
        help="the VLM's sampling temperature, 0 to 2 (default 0; none sent to Anthropic); the paper states none",
    )
    parser.add_argument(
        "--call-deadline",
        dest="call_deadline_s",
        type=_positive_seconds,
        metavar="S",
        help=f"longest time of one VLM call in seconds, its retries and re-ask included; a call past it ends as "
        f"a timeout (default {DEFAULT_CALL_DEADLINE_S:g}; each request at most {DEFAULT_TIMEOUT_S:g}, "
        "its whole reply included)",
    )


def _add_limit_arguments(parser: argparse.ArgumentParser) -> None:
    """The episode's execution bounds (:mod:`apvlm.episode.limits`), shared by ``apvlm run`` and ``apvlm eval``."""
    from apvlm.episode.limits import DEFAULT_EPISODE_DEADLINE_S, DEFAULT_MAX_TRANSPORT_FAILURES

    parser.add_argument(
        "--episode-deadline",
        type=_positive_seconds,
        default=DEFAULT_EPISODE_DEADLINE_S,
        metavar="S",
        help=f"wall-clock deadline of one episode in seconds; it then ends as 'deadline' "
        f"(default {DEFAULT_EPISODE_DEADLINE_S:g})",
    )
    parser.add_argument(
        "--max-vlm-failures",
        type=_positive_int,
        default=DEFAULT_MAX_TRANSPORT_FAILURES,
        metavar="K",
        help="end an episode as 'vlm_unavailable' after K VLM calls in a row fail in transport (timeout, "
        "connection or server error, rate limit, after retries) or are refused the key (HTTP 401/403) "
        f"(default {DEFAULT_MAX_TRANSPORT_FAILURES})",
    )


def _limits(args: argparse.Namespace) -> EpisodeLimits:
    from apvlm.episode.limits import EpisodeLimits

    return EpisodeLimits(deadline_s=args.episode_deadline, max_transport_failures=args.max_vlm_failures)


def _add_action_space_argument(parser: argparse.ArgumentParser) -> None:
    from apvlm.methods.registry import REGISTRY

    baselines = ", ".join(REGISTRY.names_of("baseline"))
    parser.add_argument(
        "--action-space",
        default="3Dx",
        choices=REGISTRY.names,
        help=f"an AP-VLM action space, or a baseline ({baselines}); default 3Dx",
    )


def _add_agent_arguments(parser: argparse.ArgumentParser) -> None:
    """The agent's flags, shared by ``apvlm run`` and ``apvlm eval``.

    Each flag's ``dest`` is the :class:`~apvlm.episode.loop.AgentConfig` field it sets and its
    default is None (not given), so :func:`_agent_flags` picks up a new field's flag without more
    code, and ``apvlm eval`` overrides a sweep file's ``[agent]`` table only with flags given.
    """
    from apvlm.episode.loop import AGENT_MODES, BUDGETS, AgentConfig

    d = AgentConfig()
    parser.add_argument("--mode", choices=list(AGENT_MODES), help=f"how the agent asks (default {d.mode})")
    parser.add_argument(
        "--max-iterations", type=_positive_int, help=f"the iteration budget (default {d.max_iterations})"
    )
    parser.add_argument(
        "--budget",
        choices=list(BUDGETS),
        help=f"what --max-iterations counts: moves, each followed by a verdict, or analyzer verdicts "
        f"(default {d.budget}; see docs/metrics.md)",
    )
    parser.add_argument(
        "--confidence",
        dest="confidence_threshold",
        type=_unit_float,
        help=f"answer threshold (default {d.confidence_threshold})",
    )
    parser.add_argument(
        "--max-reasks",
        type=_non_negative_int,
        help=f"re-asks of the policy after an invalid or refused action (default {d.max_reasks})",
    )
    parser.add_argument(
        "--on-refused",
        choices=["reask", "nearest"],
        help=f"what to do with an invalid or unreachable action (default {d.on_refused})",
    )
    parser.add_argument(
        "--labels",
        choices=["xyz", "xy"],
        help=f"3D grid labels: xyz, ours, '(x; y; z)' with a colour per level; xy, the paper's '(x; y)' "
        f"(default {d.labels})",
    )
    parser.add_argument(
        "--history-images",
        type=_non_negative_int,
        metavar="K",
        help=f"also show the policy the raw views of the last K steps after home (default {d.history_images}, "
        "as the paper)",
    )


def _add_convention_arguments(parser: argparse.ArgumentParser) -> None:
    """The report's metric conventions (docs/metrics.md), shared by ``apvlm eval`` and ``apvlm report``."""
    parser.add_argument(
        "--reference",
        choices=["best-view", "goal"],
        default="best-view",
        help="what PE, OE and OSR are measured against: the trial's best view of the target (default) or the "
        "scene file's [goal]; see docs/metrics.md",
    )
    parser.add_argument(
        "--tlp",
        choices=["ready", "home"],
        default="ready",
        help="TLP convention: from the arm's ready configuration through the home view (the paper's, "
        "default) or from the home view; see docs/metrics.md",
    )


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _folder_name(text: str) -> str:
    """An ``--out`` folder: an empty name would quietly mean the current folder (or the default)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("empty folder name; name the folder to write into")
    return text


def _non_negative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be at least 0, got {value}")
    return value


def _temperature(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 2.0:
        raise argparse.ArgumentTypeError(f"must lie in [0, 2], got {value}")
    return value


def _positive_number(unit: str) -> Callable[[str], float]:
    """An argparse type: a finite number above 0 of ``unit``; anything else is refused, naming what was typed."""

    def parse(text: str) -> float:
        import math

        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"must be a positive number of {unit}, got {text}")
        return value

    return parse


_positive_seconds = _positive_number("seconds")
_budget_usd = _positive_number("USD")


def _unit_float(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must lie in [0, 1], got {value}")
    return value


def _client_options(args: argparse.Namespace) -> dict[str, Any]:
    """Options every episode's VLM client is built with (plain values: they go to worker processes)."""
    options: dict[str, Any] = {}
    if args.base_url:
        options["base_url"] = args.base_url
    if args.cache:
        options["cache"] = str(Path(args.cache).expanduser())
        options["cache_mode"] = args.cache_mode
    if args.prices:
        options["prices"] = str(Path(args.prices).expanduser())
    if args.temperature is not None:
        options["temperature"] = args.temperature
    if args.call_deadline_s is not None:
        options["call_deadline_s"] = args.call_deadline_s
    return options


class _CommandParser(argparse.ArgumentParser):
    """A sub-command's parser that adds its arguments the first time it parses (or shows its help).

    The arguments of ``run`` take their choices and defaults from the robots, the methods, the
    agent and the VLM clients, which take a second to import; so ``apvlm --help`` imports none of
    them and each command imports only what its own arguments need.

    Args:
        arguments: Adds the command's arguments (and its ``func``) to this parser; None for a
            parser built whole (a command's own sub-commands).
    """

    def __init__(self, *args: Any, arguments: Callable[[argparse.ArgumentParser], None] | None = None, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._arguments = arguments

    def complete(self) -> _CommandParser:
        """This parser with its arguments added (once)."""
        if self._arguments is not None:
            add, self._arguments = self._arguments, None
            add(self)
        return self

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        return super(_CommandParser, self.complete()).parse_known_args(args, namespace)


def _scenes_arguments(scenes: argparse.ArgumentParser) -> None:
    from apvlm.app.worlds import ROBOTS
    from apvlm.core.scene import TIERS

    scenes.add_argument("--check", metavar="FILE", help="validate this scene file (or packaged name)")
    scenes.add_argument(
        "--render",
        metavar="DIR",
        help="render every scene from home, goal and the side; with --set, the set's contact sheets: home and "
        "best view of each scene, one image per tier",
    )
    scenes.add_argument(
        "--set", metavar="NAME", help="a benchmark set, e.g. apvlm-bench-v1: list its scenes, or render them"
    )
    scenes.add_argument("--robot", choices=ROBOTS, default="panda")
    scenes.add_argument(
        "--generate",
        type=_positive_int,
        metavar="N",
        help="generate N scenes of --tier into --out, each checked on panda and ur5e before it is written",
    )
    scenes.add_argument("--seed", type=_non_negative_int, default=0, help="the generation's seed (default 0)")
    scenes.add_argument("--tier", choices=TIERS, help="the generated scenes' tier")
    scenes.add_argument("--out", type=_folder_name, help="folder of the generated scenes and their MANIFEST.sha256")
    scenes.add_argument(
        "--overwrite", action="store_true", help="replace generated scene files already in --out (else refused)"
    )
    scenes.add_argument("--no-progress", action="store_true", help="no progress bar")
    scenes.set_defaults(func=_cmd_scenes)


def _overlay_arguments(overlay: argparse.ArgumentParser) -> None:
    from apvlm.cli.overlay import add_overlay_arguments

    add_overlay_arguments(overlay)


def _run_arguments(run: argparse.ArgumentParser) -> None:
    from apvlm.app.worlds import ROBOTS
    from apvlm.cli.hardware import add_hardware_arguments

    run.add_argument("--scene", required=True, help="packaged scene name or TOML file")
    run.add_argument(
        "--robot", choices=ROBOTS, help="robot model (default panda; with --arm: fr3 for franky, ur5e for ur)"
    )
    run.add_argument(
        "--vlm",
        default="oracle",
        help="oracle, random, human, replay:DIR, openai:MODEL, "
        "anthropic:MODEL, gemini:MODEL, ollama:MODEL, openai-compatible:MODEL (default oracle)",
    )
    _add_client_arguments(run)
    run.add_argument("--llm", help="TGCSR's language model (default: the --vlm model)")
    run.add_argument("--seed", type=_non_negative_int, default=0, help="the trial's seed (default 0)")
    run.add_argument("--out", type=_folder_name, help="episode folder (default runs/<scene>_<space>_<seed>)")
    _add_overwrite_argument(run)
    run.add_argument("--video", action="store_true", help="also write episode.mp4 (GIF without an encoder)")
    run.add_argument("--video-fps", type=_positive_int, default=15)
    run.add_argument("--rerun", action="store_true", help="also write episode.rrd (needs apvlm[rerun])")
    _add_action_space_argument(run)
    _add_agent_arguments(run)
    _add_limit_arguments(run)
    add_hardware_arguments(run)
    run.set_defaults(func=_cmd_run)


def _eval_arguments(ev: argparse.ArgumentParser) -> None:
    ev.add_argument(
        "--protocol",
        choices=["table1", "exp2", "bench"],
        help="the paper's Table I or Exp2 design, or the benchmark apvlm-bench-v1 (on panda and ur5e, beside "
        "the oracle ceiling and the random floor)",
    )
    ev.add_argument("--sweep", metavar="FILE", help="a sweep file (TOML): scenes x robots x methods x vlms x trials")
    ev.add_argument(
        "--vlm",
        help="VLM spec, e.g. openai:gpt-4o (default for protocols: the ground-truth oracle, an upper bound, "
        "with a notice; overrides a sweep file's vlms)",
    )
    ev.add_argument(
        "--methods",
        nargs="+",
        metavar="METHOD",
        help="the methods to run, e.g. 3Dx 2DA TGCSR (overrides the protocol's, for bench 3Dx, or the sweep file's)",
    )
    ev.add_argument("--llm", help="TGCSR's language model (default: the VLM)")
    _add_client_arguments(ev)
    ev.add_argument("--trials", type=_positive_int, help="trials per cell (overrides the protocol's or file's)")
    ev.add_argument("--base-seed", type=_non_negative_int, default=0, help="seed of the first trial (default 0)")
    ev.add_argument("--workers", type=_positive_int, default=1, help="parallel episodes (default 1)")
    ev.add_argument("--executor", choices=["local", "ray"], default="local")
    ev.add_argument("--address", help="Ray cluster address (default: start a local Ray instance)")
    ev.add_argument(
        "--budget-usd",
        type=_budget_usd,
        metavar="USD",
        help="stop starting episodes once the episodes run now have cost this much (a positive number)",
    )
    ev.add_argument("--no-progress", action="store_true", help="no progress bar")
    ev.add_argument("--dry-run", action="store_true", help="list what would run and estimate its cost; run nothing")
    ev.add_argument(
        "--out", type=_folder_name, required=True, help="sweep folder; rerun with the same folder to resume"
    )
    _add_convention_arguments(ev)
    _add_agent_arguments(ev)
    _add_limit_arguments(ev)
    ev.set_defaults(func=_cmd_eval)


def _report_arguments(report: argparse.ArgumentParser) -> None:
    report.add_argument("folder")
    _add_convention_arguments(report)
    report.set_defaults(func=_cmd_report)


def _bench_arguments(bench: argparse.ArgumentParser) -> None:
    bench.set_defaults(func=_cmd_bench)


def _demo_arguments(demo: argparse.ArgumentParser) -> None:
    from apvlm.app.worlds import ROBOTS

    demo.add_argument("--robot", choices=ROBOTS, default="panda")
    demo.add_argument("--out", type=_folder_name, default="runs/demo", help="output folder (default: runs/demo)")
    _add_overwrite_argument(demo)
    demo.set_defaults(func=_cmd_demo)


def _robot_arguments(robot: argparse.ArgumentParser) -> None:
    from apvlm.app.worlds import ROBOTS
    from apvlm.cli.hardware import add_robot_arguments

    add_robot_arguments(robot, ROBOTS)


def _calibrate_arguments(calibrate: argparse.ArgumentParser) -> None:
    from apvlm.cli.calibrate import add_calibrate_arguments

    add_calibrate_arguments(calibrate)


_COMMANDS: tuple[tuple[str, str, Callable[[argparse.ArgumentParser], None]], ...] = (
    (
        "scenes",
        "list the packaged scenes or a benchmark set's, validate, render, or generate checked scenes",
        _scenes_arguments,
    ),
    ("overlay", "draw the AP-VLM grid on your own photograph of the marker table", _overlay_arguments),
    ("run", "run one episode", _run_arguments),
    ("eval", "run a paper protocol or a sweep file, resumably", _eval_arguments),
    (
        "report",
        "tables (Markdown, CSV, LaTeX), plots and pages of a sweep folder, or the page of an episode folder",
        _report_arguments,
    ),
    ("bench", "per-stage timings of the simulated world, as JSON", _bench_arguments),
    ("demo", "one oracle episode on the inclined-mug scene, no API key needed", _demo_arguments),
    ("robot", "check a real arm: connect, versions, a 2 cm motion and back", _robot_arguments),
    ("calibrate", "calibrate a camera's intrinsics or the hand-eye transform", _calibrate_arguments),
)
"""The sub-commands in the order ``apvlm --help`` lists them: name, help line, and what adds their arguments."""


class _Version(argparse.Action):
    """``--version``: looks the installed version up only when asked (reading it takes 40 ms)."""

    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS, **kwargs: Any):
        super().__init__(option_strings, dest, nargs=0, help="show program's version number and exit", **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, namespace: Any, values: Any, option_string: Any = None):
        from apvlm import __version__

        print(f"apvlm {__version__}")
        parser.exit()


def _parser() -> argparse.ArgumentParser:
    """The ``apvlm`` parser; each sub-command's arguments are added when it is chosen (:class:`_CommandParser`)."""
    parser = argparse.ArgumentParser(prog="apvlm", description="AP-VLM: scene exploration by vision-language models")
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_CommandParser)
    for name, help_line, arguments in _COMMANDS:
        sub.add_parser(name, help=help_line, arguments=arguments)
    return parser


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is, so that it unwinds as Ctrl-C does."""


def _on_sigterm(signum: int, frame: object) -> None:
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second SIGTERM must not cut the clean-up short
    raise _Terminated


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``apvlm`` console script."""
    args = _parser().parse_args(argv)
    import signal
    import threading

    in_main_thread = threading.current_thread() is threading.main_thread()  # where signals are handled
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if in_main_thread else None
    try:
        return args.func(args)
    except _Terminated:
        print("apvlm: terminated (SIGTERM)", file=sys.stderr)
        return ExitCode.TERMINATED
    except WorldHalted as halt:  # on the way to the first view, before an episode had begun
        print(printable(f"apvlm: the arm halted before the episode began: {halt}"), file=sys.stderr)
        return ExitCode.HALTED
    except ApvlmError as error:
        print(printable(f"apvlm: error: {error}"), file=sys.stderr)
        return ExitCode.USAGE
    except OSError as error:  # a folder or file the user named cannot be used
        where = f": {error.filename}" if error.filename else ""
        print(printable(f"apvlm: error: {error.strerror or error}{where}"), file=sys.stderr)
        return ExitCode.USAGE
    except KeyboardInterrupt as stop:  # Ctrl-C, or the end of a person's input at --vlm human (its message)
        print(printable(f"apvlm: {stop}") if str(stop) else "apvlm: interrupted", file=sys.stderr)
        return ExitCode.INTERRUPTED
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())

"""The AP-VLM loop: Perception Analyzer, Enhanced Observation, Active Perception Policy, Knowledge.

One episode (paper, "Iterative Exploration Process"): the camera starts at the home view and
takes o_0. At each iteration the analyzer judges the current view; when it answers with a
confidence at or above the threshold the episode ends. Otherwise the Enhanced Observation draws
the grid over the view, the policy (given the overlay, o_0 unless the space is 3DxN, and the
Knowledge, which in 3DxN names step 0 without the analyzer's verdict on o_0) names an action,
the action is validated against the action space and the robot (reachability, collisions), the
camera moves, and the next view is taken. After the iteration budget (:attr:`AgentConfig.budget`)
the episode ends with the best answer given so far.

Modes: ``two-call`` (the paper's: one analyzer call, then one policy call per iteration) and
``one-call`` (one reply that either answers or moves). Both are recorded the same way.

Failures are recorded outcomes, never exceptions: an invalid or unreachable action is explained
to the model, which is asked again (at most ``max_reasks`` times), or, with
``on_refused="nearest"``, replaced by the nearest reachable candidate of the space; a failed VLM
call ends the iteration's motion (the camera stays) and the loop goes on, unless the episode
reaches one of its :class:`~apvlm.episode.limits.EpisodeLimits`: its wall-clock deadline (it
ends ``deadline``) or a run of VLM calls that failed in transport (it ends ``vlm_unavailable``).

The agent drives a :class:`~apvlm.world.World` only. The episode is scored afterwards
(:func:`conclude`) against a :class:`~apvlm.world.ground_truth.GroundTruth` the agent never sees.
The English the policy reads (the action space, the re-ask feedback, the Knowledge) lives in
packaged prompt fragments (:mod:`apvlm.episode.wording`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import cv2
import numpy as np
from pydantic import TypeAdapter, ValidationError

from apvlm.core.errors import ApvlmError, ConfigError
from apvlm.core.files import image_bytes
from apvlm.core.geometry import as_xyz
from apvlm.episode.actions import (
    Action,
    ActionError,
    ActionSpace,
    action_from_reply,
    candidate_actions,
    lowest_level,
    make_grid,
)
from apvlm.episode.knowledge import Knowledge, Visit
from apvlm.episode.limits import DEADLINE, VLM_UNAVAILABLE, EpisodeLimits, LimitReached, LimitWatch
from apvlm.episode.metrics import episode_metrics
from apvlm.episode.reference import ReferenceView, best_view
from apvlm.episode.wording import Reask, describe_action_space, fragment
from apvlm.perception.grid import Grid
from apvlm.perception.observer import EnhancedObserver
from apvlm.vlm import CallRecord, ImageInput, Request, VLMClient
from apvlm.vlm.replies import AnalyzerReply, one_call_reply_model, policy_reply_model
from apvlm.world.ground_truth import GroundTruth
from apvlm.world.protocol import Motion, Observation, World, WorldHalted

__all__ = [
    "AgentMode",
    "AGENT_MODES",
    "agent_mode",
    "Budget",
    "BUDGETS",
    "verdict_limit",
    "AgentConfig",
    "Step",
    "Episode",
    "conclude",
    "run_episode",
    "reply_models",
]


AgentMode = Literal["two-call", "one-call"]
"""How the agent asks: analyzer and policy in two calls per view, or both in one call."""

AGENT_MODES: tuple[AgentMode, ...] = get_args(AgentMode)

_SAME_VERTEX_M = 0.02  # a visit this close to a vertex [m] (in the plane, for 2D) was at the vertex


def agent_mode(name: str) -> AgentMode:
    """``name`` as an :data:`AgentMode`; :class:`ConfigError` naming the choices otherwise."""
    for mode in AGENT_MODES:
        if mode == name:
            return mode
    raise ConfigError(f"mode must be 'two-call' or 'one-call', not {name!r}")


Budget = Literal["moves", "verdicts"]
"""What ``max_iterations`` counts: moves (each followed by a verdict) or analyzer verdicts."""

BUDGETS: tuple[Budget, ...] = get_args(Budget)


def verdict_limit(max_iterations: int, budget: str) -> int:
    """The most analyzer verdicts (views judged, home included) an episode may take.

    ``moves``: ``max_iterations`` moves, each followed by a verdict, after the one at home:
    ``max_iterations + 1`` verdicts. ``verdicts``: ``max_iterations`` verdicts, so one move fewer.
    An iteration whose action was refused or failed still spends its move: a policy that never
    names a valid action cannot keep the episode going.

    Raises:
        ConfigError: ``budget`` is neither.
    """
    if budget not in BUDGETS:
        raise ConfigError(f"budget must be 'moves' or 'verdicts', not {budget!r}")
    return max_iterations + 1 if budget == "moves" else max_iterations


@dataclass(frozen=True)
class AgentConfig:
    """How the agent runs; defaults reproduce the paper.

    The action space is not part of it: a method (:mod:`apvlm.methods.registry`) hands the loop
    its :class:`~apvlm.episode.actions.ActionSpace`, resolved once from its name.

    Attributes:
        mode: ``two-call`` or ``one-call``.
        max_iterations: The iteration budget (paper: "a maximum of 10 iterations"); what it
            counts is ``budget``.
        budget: ``moves`` (the default: at most ``max_iterations`` moves, each followed by a
            verdict, so 11 verdicts for 10) or ``verdicts`` (at most ``max_iterations``
            verdicts, home included, so 9 moves for 10: what apvlm did before this option).
            The paper's Termination Criteria count actions ("a predefined limit on the number
            of actions") and its loop has the analyzer judge every new view ("After executing
            the action ... The Perception Analyzer processes this new image"), so the default
            spends the budget on moves and judges the last view (:func:`verdict_limit`,
            docs/metrics.md).

    Settings from outside (a sweep file's ``[agent]`` table, the command line) go through
    :meth:`from_settings`; :meth:`settings` gives back the ones that differ from the defaults.
        confidence_threshold: Confidence at which an answer ends the episode (paper: "a high
            certainty score"; we use 0.7).
        max_reasks: How often the policy is asked again after an invalid or refused action.
        on_refused: ``reask`` (tell the model why and ask again) or ``nearest`` (use the nearest
            reachable candidate of the space instead).
        labels: How the overlay labels a 3D grid's vertices: ``xyz`` (ours, the default:
            ``"(x; y; z)"`` and a colour per level, so that a label names one vertex) or ``xy``
            (the paper's ``"(x; y)"`` in one colour; the policy's text says how to count the
            level). 2D grids read ``"(x; y)"`` either way. See :mod:`apvlm.perception.drawing`.
        history_images: How many earlier views the policy sees besides the current overlay
            (and o_0): the raw views of the last ``history_images`` steps after home, each
            captioned with its step. The paper's Knowledge holds "the history of observations
            and grid vertices" but shows no image of it; 0, the default, sends none (the paper's
            evident setting). o_0 is never among them: it is shown on its own, or, in 3DxN, not
            at all.
    """

    mode: AgentMode = "two-call"
    max_iterations: int = 10
    budget: Budget = "moves"
    confidence_threshold: float = 0.7
    max_reasks: int = 2
    on_refused: Literal["reask", "nearest"] = "reask"
    labels: Literal["xy", "xyz"] = "xyz"
    history_images: int = 0

    def __post_init__(self) -> None:
        if self.max_iterations < 1:
            raise ConfigError(f"max_iterations must be at least 1, got {self.max_iterations}")
        verdict_limit(self.max_iterations, self.budget)  # names the choices of a bad budget
        if self.max_reasks < 0:
            raise ConfigError(f"max_reasks must be at least 0, got {self.max_reasks}")
        if self.confidence_threshold < 0:
            raise ConfigError(f"confidence_threshold must not be negative, got {self.confidence_threshold}")
        agent_mode(self.mode)  # a mode from outside the type checker (a CLI flag, a file)
        if self.on_refused not in ("reask", "nearest"):
            raise ConfigError(f"on_refused must be 'reask' or 'nearest', not {self.on_refused!r}")
        if self.labels not in ("xy", "xyz"):
            raise ConfigError(f"labels must be 'xy' or 'xyz', not {self.labels!r}")
        if isinstance(self.history_images, bool) or not isinstance(self.history_images, int):
            raise ConfigError(f"history_images must be a whole number, got {self.history_images!r}")
        if self.history_images < 0:
            raise ConfigError(f"history_images must be at least 0, got {self.history_images}")

    @classmethod
    def from_settings(cls, settings: Mapping[str, Any], *, where: str = "agent settings") -> AgentConfig:
        """The configuration with ``settings`` (field name -> value) over the defaults.

        Values are validated against the fields' types (a TOML integer for a float is fine).

        Raises:
            ConfigError: One line, starting with ``where``, naming an unknown field (and the
                known ones) or the first invalid value.
        """
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(settings) - set(names))
        if unknown:
            raise ConfigError(f"{where}: unknown setting(s) {unknown}; choose from {names}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in settings.items()}
        try:
            return _adapter(cls).validate_python(values)
        except ValidationError as error:
            first = error.errors()[0]
            loc = ".".join(str(p) for p in first["loc"])
            raise ConfigError(f"{where}: {loc}: {first['msg']}") from None
        except ConfigError as error:
            raise ConfigError(f"{where}: {error}") from None

    def settings(self) -> dict[str, Any]:
        """The fields whose values differ from the defaults (field name -> value)."""
        out = {}
        for f in dataclasses.fields(self):
            default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
            value = getattr(self, f.name)
            if value != default:
                out[f.name] = value
        return out

    @property
    def max_verdicts(self) -> int:
        """The most analyzer verdicts of an episode (:func:`verdict_limit`)."""
        return verdict_limit(self.max_iterations, self.budget)

    @property
    def max_moves(self) -> int:
        """The most moves of an episode: one fewer than :attr:`max_verdicts`."""
        return self.max_verdicts - 1


_ADAPTERS: dict[type, TypeAdapter[Any]] = {}


def _adapter(cls: type) -> TypeAdapter[Any]:
    """The validator of a configuration dataclass, built once (building one takes milliseconds)."""
    adapter = _ADAPTERS.get(cls)
    if adapter is None:
        adapter = _ADAPTERS[cls] = TypeAdapter(cls)
    return adapter


_NO_PIXELS = np.empty((0, 0, 3), np.uint8)
_NO_PIXELS.flags.writeable = False


def png_file(rgb: np.ndarray) -> bytes:
    """The PNG file of an (H, W, 3) uint8 RGB image, as an episode folder holds it."""
    return image_bytes(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), ".png")


@dataclass
class Step:
    """One iteration of an episode.

    A finished step's images are kept as the PNG files its episode folder will hold
    (:meth:`pack`): a raw view and an overlay are 0.9 MiB each at 640 x 480, their PNGs tens
    of kB, and an episode keeps every step until it is written.

    Attributes:
        index: Iteration number, 0 at home.
        T_base_cam: (4, 4) camera pose when the view was taken.
        observation: The raw view; once packed, its ``rgb`` is an empty (0, 0, 3) array.
        overlay: The Enhanced Observation shown to the policy (None when not needed); once
            packed, an empty (0, 0, 3) array.
        overlay_source: Where the grid's pose came from (markers, fallback, kinematics).
        calls: The VLM calls of the iteration, in order.
        analysis: The analyzer's parsed verdict, or None.
        attempts: One line per proposed action: what was proposed and what became of it.
        action: The executed action, or None.
        motion: The executed motion (its camera path, length and duration), or None.
        outcome: What the iteration ended with (``answered``, ``moved``, ``no_action: ...``, ...).
        packed: ``(view, overlay or None)`` PNG files of a packed step, else None.
    """

    index: int
    T_base_cam: np.ndarray
    observation: Observation
    overlay: np.ndarray | None = None
    overlay_source: str | None = None
    calls: list[CallRecord] = field(default_factory=list)
    analysis: AnalyzerReply | None = None
    attempts: list[str] = field(default_factory=list)
    action: Action | None = None
    motion: Motion | None = None
    outcome: str = ""
    packed: tuple[bytes, bytes | None] | None = field(default=None, repr=False)

    def png_files(self) -> tuple[bytes, bytes | None]:
        """The step's view and overlay (None when it has none) as PNG files (:func:`png_file`):
        a packed step's kept ones, else encoded now."""
        if self.packed is not None:
            return self.packed
        return png_file(self.observation.rgb), None if self.overlay is None else png_file(self.overlay)

    def pack(self, files: tuple[bytes, bytes | None] | None = None) -> None:
        """Keep the step's images as their PNG files only (:attr:`packed`) and let go of their
        pixels; for a step no one will show again (PNG is lossless: the files decode to them).

        Args:
            files: The files, as :meth:`png_files` gave them (encoded beside the loop); None
                encodes them now.
        """
        if self.packed is None:
            self.packed = files if files is not None else self.png_files()
            self.observation = dataclasses.replace(self.observation, rgb=_NO_PIXELS)
            if self.overlay is not None:
                self.overlay = _NO_PIXELS

    def try_motion(self, action: Action, motion: Motion, *, description: str | None = None) -> bool:
        """Note what became of moving by ``action`` (the attempt's line reads ``description``,
        the action's own by default); an executed motion becomes the step's action and motion."""
        what = description if description is not None else action.describe()
        self.attempts.append(f"{what}: " + ("moved" if motion.ok else f"refused ({motion.reason})"))
        if motion.ok:
            self.action, self.motion, self.outcome = action, motion, "moved"
        return motion.ok


@dataclass
class Episode:
    """A finished episode: its steps, answer, termination and metrics.

    Attributes:
        method: The registry name of the method that ran it (an action space, ``TGCSR``, ``NBV``;
            :mod:`apvlm.methods.registry`); records write it as ``action_space``.
        config: The loop settings it ran with.
        space: The AP-VLM action space the loop moved on (None for the baselines).
        answer: The final answer: the one that ended the episode with a confidence at or above the
            threshold (``termination == "answered"``); empty otherwise.
        confidence: Its confidence.
        success: Whether the final answer matches one of the scene's accepted answers. An episode
            that never reached the threshold has no final answer and does not succeed.
        best_guess: The most confident answer given at all, even below the threshold (for
            analysis only; it never counts as success).
        grid: The grid the policy was shown, anchored where the run's markers put it (None for
            NAP and for baselines without one); records carry it so readers need not rebuild it.
        reference: The trial's derived reference view PE / OE / OSR were measured against
            (:mod:`apvlm.episode.reference`); None when none could be derived, and the metrics
            were measured against the scene's goal view instead.
    """

    query: str
    method: str
    config: AgentConfig
    steps: list[Step]
    answer: str
    confidence: float
    success: bool
    termination: str
    trajectory: np.ndarray
    metrics: dict[str, Any]
    best_guess: str = ""
    space: ActionSpace | None = None
    grid: Grid | None = None
    reference: ReferenceView | None = None


def conclude(
    world: World,
    truth: GroundTruth,
    *,
    query: str,
    method: str,
    config: AgentConfig,
    steps: list[Step],
    trajectory: np.ndarray,
    termination: str,
    answer: str = "",
    confidence: float = 0.0,
    best_guess: str = "",
    extra_metrics: dict[str, Any] | None = None,
    space: ActionSpace | None = None,
    grid: Grid | None = None,
    arm_views: bool = True,
    reference: ReferenceView | None = None,
    viewpoints: np.ndarray | None = None,
) -> Episode:
    """The finished :class:`Episode`, scored the same way for AP-VLM and the baselines.

    ``answer`` counts only when ``termination`` is ``answered`` (see :class:`Episode`); it
    succeeds when ``truth``'s scene accepts it. The metrics compare the camera's final pose
    (``world.T_base_cam``), its viewpoints (the steps' views) and ``trajectory`` (N, 3) [m]
    with the trial's reference view (``reference``, derived from ``truth`` by
    :func:`~apvlm.episode.reference.best_view` when not given; ``truth``'s goal view when none
    can be derived) and, when the scene file has a ``[goal]``, with that goal view too.
    ``viewpoints`` (N, 3) [m] are where the robot's camera stopped and looked, for the oracle
    hit; by default the steps' camera positions (a method whose views are not the robot's, as
    TGCSR's fixed cameras, passes its own). The arm's approach to the home view
    (:meth:`~apvlm.world.World.approach_path`) is measured for methods whose views the arm's
    camera takes (``arm_views``); a method of fixed cameras (TGCSR) has none, and its approach
    length is 0.
    """
    approach: np.ndarray | None = np.empty((0, 3))  # fixed cameras (arm_views False): no approach, 0 m
    if arm_views:
        path = world.approach_path()
        approach = path if len(path) else None  # a failed plan has no length, not 0 m
    final = answer if termination == "answered" else ""
    trajectory = np.asarray(trajectory, dtype=float).reshape(-1, 3)
    if reference is None:
        reference = best_view(world, truth)
    T_base_reference = reference.T_base_cam if reference is not None else truth.T_base_goal
    T_base_goal = truth.T_base_goal if truth.scene.goal is not None else None
    return Episode(
        query=query,
        method=method,
        config=config,
        steps=steps,
        answer=final,
        confidence=confidence if final else 0.0,
        success=bool(final) and truth.scene.accepts(final),
        termination=termination,
        trajectory=trajectory,
        metrics={
            **episode_metrics(
                trajectory,
                steps,
                T_base_final=world.T_base_cam,
                T_base_reference=T_base_reference,
                T_base_goal=T_base_goal,
                viewpoints=viewpoints,
                approach=approach,
            ),
            **(extra_metrics or {}),
        },
        best_guess=best_guess or final,
        space=space,
        grid=grid,
        reference=reference,
    )


def reply_models(space: ActionSpace, grid: Grid, *, labels: Literal["xy", "xyz"] = "xyz") -> tuple[type, type]:
    """The (policy, one-call) reply models of a moving action space: only the fields it allows,
    the vertex labels the camera may go to, or the cube's bounds in grid units (z from the lowest
    level the space allows, :func:`~apvlm.episode.actions.lowest_level`). ``labels`` is the
    run's :attr:`AgentConfig.labels`: the schema describes a vertex by what the overlay draws."""
    if not space.labels:
        drawn = "none"
    else:
        drawn = "xy" if labels == "xy" and grid.shape[2] > 1 else "full"
    kwargs: dict[str, Any] = dict(
        target=space.target,
        rotations=space.rotations,
        rotation_deg=int(round(space.rotation_deg)),
        drawn_labels=drawn,
    )
    if space.target == "vertex":
        kwargs["vertices"] = sorted({a.vertex for a in candidate_actions(space, grid)})
    else:
        nx, ny, nz = grid.shape
        kwargs["point_bounds"] = [(0.0, nx - 1.0), (0.0, ny - 1.0), (lowest_level(space, grid), nz - 1.0)]
    return policy_reply_model(**kwargs), one_call_reply_model(**kwargs)


@dataclass(frozen=True)
class _Ending:
    """What an episode ended with, before scoring."""

    steps: list[Step]
    trajectory: np.ndarray
    termination: str
    answer: str
    confidence: float
    best_guess: str


class _Agent:
    """The state of one episode (see :func:`run_episode`)."""

    def __init__(
        self,
        world: World,
        client: VLMClient,
        config: AgentConfig,
        *,
        space: ActionSpace,
        query: str,
        on_step: Callable[[Step], None] | None,
        limits: EpisodeLimits,
    ) -> None:
        self.world = world
        self.watch = LimitWatch(limits)
        self.client = client
        self.config = config
        self.space = space
        self.grid = make_grid(self.space, world.markers.reference.T_base_marker)
        self.knowledge = Knowledge()
        self._steps: list[Step] = []  # the episode's steps so far (their views, for history_images)
        self._arrived_by: Action | None = None
        self._overlay: ImageInput | None = None  # the current step's overlay, once drawn
        self._encoding: dict[int, Future[tuple[bytes, bytes | None]]] = {}  # steps' PNG files, by index
        self.last_refusal: str | None = None
        self.on_step = on_step
        self.observer = EnhancedObserver(world.markers, self.grid) if self.grid is not None else None
        self.query = query
        if self.grid is not None:
            self.policy_model, self.one_call_model = reply_models(self.space, self.grid, labels=config.labels)
            self.space_text = describe_action_space(self.space, self.grid, levels_labelled=self.config.labels == "xyz")

    # -- VLM calls ------------------------------------------------------------------------------

    def _call(self, step: Step, request: Request) -> CallRecord:
        """Make a call that ends by the episode's deadline; :class:`LimitReached` after it when
        the episode has reached a limit."""
        record = self.client.complete(request, deadline_s=self.watch.time_left())
        step.calls.append(record)
        self.watch.note(record)
        return record

    def _analyze(self, step: Step) -> AnalyzerReply | None:
        request = Request(
            "analyzer",
            {"query": self.query},
            [(step.observation.rgb, "Current camera view")],
            reply_model=AnalyzerReply,
        )
        record = self._call(step, request)
        return record.reply_as(AnalyzerReply)

    def _decide(self, step: Step, home: ImageInput, feedback: str, *, one_call: bool):
        assert self._overlay is not None, "the step's overlay is drawn before the policy is asked"
        images: list[ImageInput | tuple[np.ndarray, str]] = [self._overlay]
        if self.space.home_image and step.index > 0:
            images.append(home)
        images += self._history(step)
        variables = {
            "query": self.query,
            "action_space": self.space_text,
            "knowledge": self.knowledge.render(home_verdict=self.space.home_image),
            "feedback": feedback,
        }
        model = self.one_call_model if one_call else self.policy_model
        record = self._call(step, Request("one_call" if one_call else "policy", variables, images, reply_model=model))
        return record, record.reply_as(model)

    def _pack_shown(self, t: int, encoder: ThreadPoolExecutor) -> None:
        """Pack the steps before step ``t`` whose images no call of step ``t`` or later shows:
        all but the last ``history_images`` after home (:meth:`_history`); o_0 stays in the loop.
        Their PNG files are encoded by ``encoder``, beside the loop (OpenCV lets go of the
        interpreter while it encodes, 10-15 ms an image here), and a step is packed once its
        files are there."""
        for step in self._steps[: max(0, t - self.config.history_images)]:
            if step.packed is None and step.index not in self._encoding:
                self._encoding[step.index] = encoder.submit(step.png_files)
        for index, files in list(self._encoding.items()):
            if files.done():
                self._steps[index].pack(files.result())
                del self._encoding[index]

    def _pack_all(self) -> None:
        """Pack every step, once the files being encoded are there."""
        for index, files in self._encoding.items():
            self._steps[index].pack(files.result())
        self._encoding.clear()
        for step in self._steps:
            step.pack()

    def _history(self, step: Step) -> list[tuple[np.ndarray, str]]:
        """The raw views of the last ``history_images`` steps before ``step``, home excluded."""
        k = self.config.history_images
        earlier = [s for s in self._steps if 0 < s.index < step.index][-k:] if k else []
        where = {v.step: v.where for v in self.knowledge.visits}
        return [
            (s.observation.rgb, fragment("image_history", step=s.index, where=where.get(s.index, "?"))) for s in earlier
        ]

    # -- actions --------------------------------------------------------------------------------

    def _moving_grid(self) -> Grid:
        """The grid actions are taken on; only a space that moves has one, and only it acts."""
        if self.grid is None:
            raise ApvlmError(f"{self.space.name} takes no actions, so it has no grid to act on")
        return self.grid

    def _to_action(self, reply) -> Action:
        return action_from_reply(
            self.space,
            self._moving_grid(),
            vertex=getattr(reply, "vertex", None),
            point=getattr(reply, "point", None),
            rot_x_deg=getattr(reply, "rot_x_deg", 0),
            rot_y_deg=getattr(reply, "rot_y_deg", 0),
        )

    def _nearest_reachable(self, wanted: Action) -> Action | None:
        here = np.asarray(wanted.position_base)
        pool = sorted(
            candidate_actions(self.space, self._moving_grid()),
            key=lambda a: float(np.linalg.norm(np.asarray(a.position_base) - here)),
        )
        for action in pool[:25]:
            if self.knowledge.revisits(action) is None and self.world.check_camera(action.camera_pose()).ok:
                return action
        return None

    def _move(self, step: Step, action: Action) -> bool:
        motion = self.world.move_camera(action.camera_pose())
        if step.try_motion(action, motion):
            self._arrived_by = action
            return True
        self.last_refusal = motion.reason
        return False

    def _act(self, step: Step, home: ImageInput, first_reply=None) -> None:
        """Ask for an action (unless ``first_reply`` is one) until one is executed or the re-asks run out."""
        feedback = ""
        reask: Reask | None = None  # why the policy was last asked again
        reply = first_reply
        for attempt in range(1 + self.config.max_reasks):
            if reply is None:
                record, parsed = self._decide(step, home, feedback, one_call=False)
                if parsed is None:
                    step.outcome = f"no_action: policy call {record.outcome}"
                    step.attempts.append(f"policy call failed: {record.outcome} ({record.error})")
                    return
                reply = parsed
            try:
                action = self._to_action(reply)
            except ActionError as error:
                step.attempts.append(f"invalid: {error}")
                reask = Reask.INVALID
                feedback = reask.feedback(error=error)
                reply = None
                continue
            earlier = self.knowledge.revisits(action)
            # a revisit is questioned once in a row: asked again, the same choice stands
            if earlier is not None and attempt < self.config.max_reasks and reask is not Reask.REVISIT:
                step.attempts.append(f"{action.describe()}: revisit of step {earlier.step}, asked again")
                reask = Reask.REVISIT
                feedback = reask.feedback(action=action.describe(), step=earlier.step)
                reply = None
                continue
            if self._move(step, action):
                return
            if self.config.on_refused == "nearest":
                alternative = self._nearest_reachable(action)
                if alternative is not None and self._move(step, alternative):
                    step.attempts[-1] += f" (nearest reachable to {action.describe()})"
                    return
            reask = Reask.UNREACHABLE
            feedback = reask.feedback(action=action.describe(), reason=self.last_refusal)
            self.knowledge.note(fragment("knowledge_unreachable", action=action.describe(), reason=self.last_refusal))
            reply = None
        step.outcome = "no_action: re-asks exhausted"

    # -- the loop -------------------------------------------------------------------------------

    def run(self) -> _Ending:
        """Run the episode from where the camera is (home); what it ended with, unscored."""
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="apvlm-png") as encoder:
            return self._run(encoder)

    def _run(self, encoder: ThreadPoolExecutor) -> _Ending:
        if self.observer is not None:
            self.observer.reset()
        home = self.world.observe()
        obs = home
        # made once: its hash and encoding go with every policy call after home
        home_image = ImageInput(home.rgb, "The home view o_0, for reference")
        steps = self._steps = []
        trajectory = [self.world.T_base_cam[:3, 3]]
        best_answer, best_confidence = "", 0.0
        final_answer, final_confidence = "", 0.0
        termination = "max_iterations"
        one_call = self.config.mode == "one-call" and self.space.moves
        for t in range(self.config.max_verdicts):
            self._pack_shown(t, encoder)
            step = Step(index=t, T_base_cam=obs.T_base_cam, observation=obs)
            steps.append(step)
            try:
                self.watch.time_left()  # between steps
                last = t == self.config.max_verdicts - 1
                if one_call and not last:
                    self._enhance(step)
                    _record, reply = self._decide(step, home_image, "", one_call=True)
                    verdict = reply
                else:
                    verdict = self._analyze(step)
                    reply = None
                if verdict is not None:
                    step.analysis = AnalyzerReply(
                        answerable=verdict.answerable,
                        answer=verdict.answer,
                        confidence=verdict.confidence,
                        reasoning=verdict.reasoning,
                    )
                self._remember(step, obs)
                if (
                    verdict is not None
                    and verdict.answerable
                    and verdict.answer
                    and verdict.confidence >= best_confidence
                ):
                    best_answer, best_confidence = verdict.answer, verdict.confidence
                if (
                    verdict is not None
                    and verdict.answerable
                    and verdict.confidence >= self.config.confidence_threshold
                ):
                    step.outcome = termination = "answered"
                    final_answer, final_confidence = verdict.answer, verdict.confidence
                    break
                if not self.space.moves:
                    step.outcome = "no_active_perception"
                    termination = "no_active_perception"
                    break
                if last:
                    step.outcome = "max_iterations"
                    break
                if step.overlay is None:  # drawn only now that the policy will see it
                    self._enhance(step)
                try:
                    self._act(step, home_image, first_reply=getattr(reply, "action", None) if one_call else None)
                    if step.motion is not None:
                        trajectory.extend(step.motion.camera_path[1:])
                    if self.on_step is not None:
                        self.on_step(step)
                    obs = self.world.observe()
                except WorldHalted as halt:  # a real arm faulted or was stopped: nothing more may move
                    step.outcome = termination = "halted"
                    step.attempts.append(f"halted: {halt}")
                    trajectory.append(self.world.T_base_cam[:3, 3])
                    break
            except LimitReached as limit:
                step.outcome = termination = limit.termination
                step.attempts.append(str(limit))
                break

        if self.on_step is not None and steps[-1].outcome in (
            "answered",
            "no_active_perception",
            "max_iterations",
            "halted",
            DEADLINE,
            VLM_UNAVAILABLE,
        ):
            self.on_step(steps[-1])
        self._overlay = None
        self._pack_all()
        return _Ending(
            steps=steps,
            trajectory=np.asarray(trajectory),
            termination=termination,
            answer=final_answer,
            confidence=final_confidence,
            best_guess=best_answer,
        )

    def _enhance(self, step: Step) -> None:
        """The Enhanced Observation of the step's view: the grid drawn over it."""
        obs = step.observation
        if self.observer is None:
            raise ApvlmError(f"{self.space.name} has no grid to draw over the view")
        eo = self.observer.observe(
            obs.rgb,
            obs.intrinsics,
            obs.T_base_cam,
            labels=self.space.labels,
            levels=self.config.labels == "xyz",
            camera_position_base=obs.T_base_cam[:3, 3],
            visited_vertex_ids=self._visited_vertex_ids(),
        )
        step.overlay, step.overlay_source = eo.image, eo.source
        # made once: the step's re-asks send it again
        self._overlay = ImageInput(eo.image, "Current view with the grid")

    def _visited_vertex_ids(self) -> tuple[int, ...]:
        """The vertices the camera has been at since home, to ring on the overlay.

        A 2D vertex puts the camera above it (at the space's ``plane_camera_height``, 0.2 m over
        the plane), so in the 2D spaces a visit is matched to a vertex in the grid's plane; in 3D
        the camera is at the vertex itself (a point of 3DC/3Dx only when it lies on one).
        """
        if self.grid is None:
            return ()
        ids = []
        plane_z = float(self.grid.heights_base[0])
        for visit in self.knowledge.visits[1:]:
            where = np.asarray(visit.position_base, dtype=float)
            if self.space.grid == "2D":
                where = np.array([where[0], where[1], plane_z])
            vertex = self.grid.nearest_vertex(where)
            if np.linalg.norm(vertex.position_base - where) < _SAME_VERTEX_M and vertex.id not in ids:
                ids.append(vertex.id)
        return tuple(ids)

    def _remember(self, step: Step, obs: Observation) -> None:
        arrived_by = self._arrived_by  # the last executed action brought the camera here
        analysis = step.analysis
        self.knowledge.add(
            Visit(
                step=step.index,
                where=arrived_by.describe() if arrived_by else fragment("knowledge_home"),
                position_base=as_xyz(obs.T_base_cam[:3, 3]),
                rot_x_deg=arrived_by.rot_x_deg if arrived_by else 0,
                rot_y_deg=arrived_by.rot_y_deg if arrived_by else 0,
                answerable=analysis.answerable if analysis else None,
                answer=analysis.answer if analysis else "",
                confidence=analysis.confidence if analysis else 0.0,
                reasoning=analysis.reasoning if analysis else "",
            )
        )


def run_episode(
    world: World,
    client: VLMClient,
    config: AgentConfig = AgentConfig(),
    *,
    space: ActionSpace,
    query: str,
    truth: GroundTruth,
    on_step: Callable[[Step], None] | None = None,
    limits: EpisodeLimits = EpisodeLimits(),
) -> Episode:
    """Run one AP-VLM episode in ``world`` with ``client`` answering; the world starts at home.

    Args:
        world: What the agent drives, camera at home.
        client: The VLM (or a ground-truth backend) answering the analyzer and policy prompts.
        config: How the agent runs.
        space: The action space the policy moves on.
        query: The question to answer (the scene's query).
        truth: Scores the finished episode (accepted answers, reference view); the agent never reads it.
        on_step: Called with each step as it finishes.
        limits: The episode's deadline and the transport failures in a row that end it.
    """
    agent = _Agent(world, client, config, space=space, query=query, on_step=on_step, limits=limits)
    ending = agent.run()
    return conclude(
        world,
        truth,
        query=query,
        method=space.name,
        config=config,
        steps=ending.steps,
        trajectory=ending.trajectory,
        termination=ending.termination,
        answer=ending.answer,
        confidence=ending.confidence,
        best_guess=ending.best_guess,
        space=space,
        grid=agent.grid,
    )

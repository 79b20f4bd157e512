"""Episode folders: the typed episode record, its one writer and its one reader.

``DIR/episode.json`` holds an :class:`EpisodeRecord`: the run's identity and configuration, the
answer, termination and metrics, per step the camera pose, the VLM calls (with their prompt
variables), the proposed and executed actions and their outcomes, and what a reader needs to
draw the episode without rebuilding it: the action space's facts, the grid the policy was shown
(anchored where the run's markers put it), the reply formats each prompt was given, the camera
intrinsics, and the table's markers, objects and table top. ``DIR/calls.jsonl`` holds every VLM
call in order (``replay:DIR`` plays them back), and there is one PNG per observation
(``step_00_view.png``) and per overlay (``step_00_overlay.png``). An episode folder is whole or
absent: it is written beside its place and renamed into it when every file is written, and an
existing episode is replaced only when asked (:func:`write_episode`).

Wall-clock fields (``started_at``, ``latency_s``, ``wall_time_s``) and ``git_revision`` are the
only parts that differ between two runs with the same seed (see :func:`without_timing`).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from apvlm import __version__
from apvlm.core.errors import ConfigError
from apvlm.core.files import check_writable_folder, write_atomic
from apvlm.core.folders import publish_folder, staging_folder
from apvlm.episode.loop import Episode, Step
from apvlm.episode.reference import Reference
from apvlm.records.errors import RecordError
from apvlm.records.grid import GridRecord
from apvlm.records.pose import Pose, vec3
from apvlm.records.scene import SceneRecord, scene_record
from apvlm.records.version import SCHEMA_VERSION, validate_record
from apvlm.vlm import CallLog, CallRecord
from apvlm.vlm.call_log import CALL_LOG_NAME

__all__ = [
    "RunIdentity",
    "HardwareRecord",
    "EPISODE_FILE",
    "TIMING_FIELDS",
    "ActionRecord",
    "ActionSpaceRecord",
    "AnalysisRecord",
    "CameraRecord",
    "EpisodeRecord",
    "EpisodeSummary",
    "Metrics",
    "MotionRecord",
    "ReferenceErrors",
    "ReferenceRecord",
    "RunConfigRecord",
    "StepRecord",
    "episode_record",
    "check_episode_folder",
    "git_revision",
    "read_episode",
    "without_timing",
    "write_episode",
]

EPISODE_FILE = "episode.json"
TIMING_FIELDS = ("started_at", "latency_s", "wall_time_s")

_STRICT = ConfigDict(frozen=True, extra="forbid")
Vec3 = tuple[float, float, float]


class AnalysisRecord(BaseModel):
    """The Perception Analyzer's verdict on a step's view (confidence in [0, 1])."""

    model_config = _STRICT

    reasoning: str = ""
    answerable: bool
    answer: str = ""
    confidence: float = 0.0


class ActionRecord(BaseModel):
    """The executed action of a step.

    Attributes:
        description: As shown to the model and in logs, e.g. ``(1; 2; 2)`` or ``(1.5; 2; 2) rot x +35``.
        vertex: The vertex label, for vertex spaces.
        grid_coords: (3,) position in grid units (x, y, level).
        position: (3,) target camera position [m], base frame.
        rot_x_deg, rot_y_deg: Rotations about the base axes [deg].
    """

    model_config = _STRICT

    description: str
    vertex: str | None = None
    grid_coords: Vec3
    position: Vec3
    rot_x_deg: int = 0
    rot_y_deg: int = 0


class MotionRecord(BaseModel):
    """The executed motion of a step: ``length`` of the camera path [m], ``duration`` [s]."""

    model_config = _STRICT

    ok: bool
    reason: str | None = None
    length: float
    duration: float


class StepRecord(BaseModel):
    """One iteration.

    Attributes:
        index: Iteration number, 0 at home.
        camera: ``T_base_cam`` (OpenCV axes) when the view was taken.
        view: File name of the view image in the episode folder.
        overlay: File name of the Enhanced Observation shown to the policy at this step, or None
            when no policy was shown one (an overlay is drawn only for a policy to see it).
        overlay_source: Where the grid's pose came from (``markers``, ``fallback``, ``kinematics``).
        analysis: The analyzer's verdict, or None when its call failed.
        calls: The VLM calls of the iteration, in order, with their prompt variables.
        attempts: One line per proposed action: what was proposed and what became of it.
        action: The executed action, or None.
        motion: The executed motion, or None.
        outcome: What the iteration ended with (``answered``, ``moved``, ``no_action: ...``, ...).
    """

    model_config = _STRICT

    index: int
    camera: Pose
    view: str
    overlay: str | None = None
    overlay_source: str | None = None
    analysis: AnalysisRecord | None = None
    calls: tuple[CallRecord, ...] = ()
    attempts: tuple[str, ...] = ()
    action: ActionRecord | None = None
    motion: MotionRecord | None = None
    outcome: str = ""


class RunConfigRecord(BaseModel):
    """The agent's configuration (see :class:`apvlm.episode.loop.AgentConfig`): every field of
    it but ``mode`` (the record's own field), so a field added there is recorded without more code.

    Attributes:
        budget: What ``max_iterations`` counted; records written before the option existed ran
            with ``verdicts``, and read so.
        labels, history_images: Records written before these options ran with their defaults.
    """

    model_config = ConfigDict(frozen=True, extra="allow")

    max_iterations: int
    budget: str = "verdicts"
    confidence_threshold: float
    max_reasks: int
    on_refused: str
    labels: str = "xyz"
    history_images: int = 0

    def describe_budget(self) -> str:
        """The iteration budget in words, e.g. ``10 moves`` or ``10 verdicts``."""
        return f"{self.max_iterations} {self.budget}"


class Metrics(BaseModel):
    """The episode's metrics (:func:`apvlm.episode.metrics.episode_metrics`); methods may add their own.

    Attributes:
        tlp: Camera path length [m]. pe: Final position error to the reference view [m].
        oe_deg: Final orientation error to it [deg]. oracle_hit: A viewpoint (a place where the
        camera stopped and looked, home included) lay within 0.1 m of it. pe_goal, oe_deg_goal,
        oracle_hit_goal: The same against the scene file's ``[goal]`` view (None without one).
        (Records written before the derived reference measured pe / oe_deg / oracle_hit against
        the goal view, with the path's transit samples counting; they have no ``reference``.)
        iterations: Analyzer verdicts. moves: Executed motions. vlm_calls: Calls, re-asks included.
        tokens_in, tokens_out: Tokens over all calls. cost_usd: Cost [USD] (priced calls).
        unpriced_calls: Calls of models not in the price table. implausible_usage_calls: Calls
        whose token counts from the server could not be true (negative, or above
        :data:`apvlm.vlm.usage.MAX_TOKENS_PER_REPLY`), counted as unknown: neither their tokens
        nor their cost are in the totals (0 in records written before they were checked).
        cache_hits: Calls served without a request. cache_write_errors: Replies the cache could not store (their calls say why in
        ``cache_error``; 0 in records written before they were counted). duration_s: Motion time [s].
        approach_length: The planned camera path [m] from the arm's ready configuration to the
            home view (None in records written before it was measured).
        reasks: VLM calls that are not iterations: ``policy_reasks`` (the policy asked again
            after an invalid, revisiting or refused action) plus ``reply_reasks`` (a second reply
            after an invalid one); None in records written before they were counted.
    """

    model_config = ConfigDict(frozen=True, extra="allow")

    tlp: float
    pe: float
    oe_deg: float
    oracle_hit: bool
    pe_goal: float | None = None
    oe_deg_goal: float | None = None
    oracle_hit_goal: bool | None = None
    iterations: int
    moves: int
    # counts and cost are never negative: a line claiming so is not a record (results.py skips it)
    vlm_calls: int = Field(ge=0)
    tokens_in: int = Field(ge=0)
    tokens_out: int = Field(ge=0)
    cost_usd: float = Field(ge=0, allow_inf_nan=False)
    unpriced_calls: int = Field(ge=0)
    implausible_usage_calls: int = Field(0, ge=0)
    cache_hits: int = Field(ge=0)
    cache_write_errors: int = Field(0, ge=0)
    duration_s: float
    approach_length: float | None = None
    reasks: int | None = None
    policy_reasks: int | None = None
    reply_reasks: int | None = None

    def tlp_of(self, convention: str) -> float | None:
        """TLP [m] in a convention: ``home`` (:attr:`tlp`) or ``ready`` (the approach to the home
        view plus :attr:`tlp`; None for a record without the approach length).

        Raises:
            RecordError: ``convention`` is neither.
        """
        if convention == "home":
            return self.tlp
        if convention == "ready":
            return None if self.approach_length is None else self.approach_length + self.tlp
        raise RecordError(f"TLP convention must be 'ready' or 'home', not {convention!r}")


class ReferenceRecord(BaseModel):
    """The view PE / OE / OSR were measured against (:mod:`apvlm.episode.reference`).

    Attributes:
        kind: ``best-view`` (derived for the trial) or ``goal`` (the scene's goal view, when no
            best view could be derived).
        pose: The reference camera pose (OpenCV axes, base frame).
        action: The candidate it is, as the 3Dx space names it (best-view only).
        target_pixels: The target's pixels from it, arm at home (best-view only).
        identifiable: Whether those reach the identifiability threshold (best-view only).
        candidates, coarse_renders, full_renders, checks: The candidate set's size and what
            finding it took (renders at 1/8 and full resolution, reachability checks).
        wall_time_s: Wall time this episode spent on it [s] (a cached trial's is a look-up).
    """

    model_config = _STRICT

    kind: Reference
    pose: Pose
    action: str | None = None
    target_pixels: int | None = None
    identifiable: bool | None = None
    candidates: int = 0
    coarse_renders: int = 0
    full_renders: int = 0
    checks: int = 0
    wall_time_s: float | None = None


class ReferenceErrors(NamedTuple):
    """PE [m], OE [deg] and the oracle hit of an episode against one reference."""

    pe: float
    oe_deg: float
    oracle_hit: bool


class ActionSpaceRecord(BaseModel):
    """The facts of an AP-VLM action space (see :class:`apvlm.episode.actions.ActionSpace`)."""

    model_config = _STRICT

    name: str
    grid: Literal["2D", "3D"] | None
    target: Literal["vertex", "point"] | None
    rotations: tuple[str, ...]
    labels: bool
    home_image: bool
    rotation_deg: float
    plane_camera_height: float
    min_camera_height: float


class CameraRecord(BaseModel):
    """The wrist camera's intrinsics: image size [px], focal lengths and principal point [px]."""

    model_config = _STRICT

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, ...] = ()

    def K(self) -> np.ndarray:
        """(3, 3) camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


class HardwareRecord(BaseModel):
    """What a real episode ran on (absent for simulated ones).

    Attributes:
        arm: The ``--arm`` spec (``franky:HOST``, ``ur:HOST``). camera: The ``--camera`` spec.
        handeye: The hand-eye file, or None for the twin's nominal mount. speed: The speed
        fraction. dry_run: Whether the arm was never commanded. versions: The driver's and the
        controller's versions.
    """

    model_config = _STRICT

    arm: str
    camera: str
    handeye: str | None = None
    speed: float
    dry_run: bool = False
    versions: dict[str, str] = {}


class RunIdentity(BaseModel):
    """Who ran an episode, on what: what the writer is told besides the episode itself.

    Attributes:
        scene: The scene's name. robot, vlm, seed, llm: The run's robot, VLM spec, trial seed and
            TGCSR's separate language model. home, goal: The home view and the trial's goal view.
        answers: The scene's accepted answers. wall_time_s: Wall time of the episode [s].
        hardware: The real arm and camera, for an episode on hardware (None in simulation).
        temperature: The sampling temperature the episode's VLM calls were sent with
            (``--temperature``; 0 by default, with the trial's seed as sampling seed); None when
            they carried none (the ground-truth policies, Anthropic by default, records from
            before this field). A replay records the temperature of the calls it replays.
    """

    model_config = _STRICT

    scene: str
    robot: str | None = None
    vlm: str | None = None
    seed: int | None = None
    home: Pose | None = None
    goal: Pose | None = None
    answers: tuple[str, ...] = ()
    llm: str | None = None
    wall_time_s: float | None = None
    hardware: HardwareRecord | None = None
    temperature: float | None = None


class EpisodeSummary(RunIdentity):
    """What every record of an episode holds: identity, configuration, outcome and metrics.

    Attributes:
        schema_version: The records' schema version (:data:`apvlm.records.version.SCHEMA_VERSION`).
        apvlm_version: The package version that wrote it. git_revision: The source revision, if known.
        The run's identity (scene, robot, vlm, seed, home, goal, answers, llm, wall_time_s) comes
        from :class:`RunIdentity`.
        action_space: The method (one of the eight spaces, or a baseline's name). mode: ``two-call`` or ``one-call``.
        config: The agent's configuration. query: The question.
        success, answer, confidence, best_guess, termination: The outcome (see :class:`apvlm.episode.loop.Episode`).
        metrics: The metrics.
        reference: The view ``metrics.pe`` / ``oe_deg`` / ``oracle_hit`` were measured against
            (None in records written before it was derived: those measured against ``goal``).
    """

    model_config = _STRICT

    schema_version: int = SCHEMA_VERSION
    apvlm_version: str
    git_revision: str | None = None
    action_space: str
    mode: str
    config: RunConfigRecord
    query: str
    success: bool
    answer: str
    confidence: float
    best_guess: str
    termination: str
    metrics: Metrics
    reference: ReferenceRecord | None = None

    def errors(self, reference: str | None = None) -> ReferenceErrors | None:
        """PE, OE and the oracle hit against ``reference``; None when the record has none against it.

        Args:
            reference: ``best-view`` (the trial's derived best view), ``goal`` (the scene
                file's ``[goal]``; see :mod:`apvlm.episode.reference`), or None for the
                record's own ``pe`` / ``oe_deg`` / ``oracle_hit``, whatever they were measured
                against (:attr:`reference` says which).

        Raises:
            ConfigError: Another reference was named.
        """
        from apvlm.episode.reference import reference_kind

        m = self.metrics
        own = ReferenceErrors(m.pe, m.oe_deg, m.oracle_hit)
        if reference is None:
            return own
        if reference_kind(reference) == "best-view":
            return own if self.reference is not None and self.reference.kind == "best-view" else None
        if m.pe_goal is not None and m.oe_deg_goal is not None and m.oracle_hit_goal is not None:
            return ReferenceErrors(m.pe_goal, m.oe_deg_goal, m.oracle_hit_goal)
        # an older record, or one whose metrics fell back to the goal view
        return own if self.reference is None or self.reference.kind == "goal" else None

    @property
    def outcome(self) -> str:
        """``correct``, ``wrong`` (an answer that is not accepted) or ``no answer``."""
        if self.success:
            return "correct"
        return "wrong" if self.answer else "no answer"


class EpisodeRecord(EpisodeSummary):
    """The whole record of one episode (``episode.json``).

    Attributes:
        trajectory: (N, 3) camera positions along the executed path [m], home first.
        steps: The iterations.
        space: The action space's facts (None for baselines).
        grid: The grid the policy was shown (None for NAP and baselines without one).
        reply_formats: Prompt name -> the ``$reply_format`` text (with the reply's JSON schema)
            that prompt was given, for the analyzer, policy and one-call prompts.
        camera: The wrist camera's intrinsics.
        layout: The table's markers, objects and table top (None when the writer had no world).
    """

    trajectory: tuple[Vec3, ...] = ()
    steps: tuple[StepRecord, ...] = ()
    space: ActionSpaceRecord | None = None
    grid: GridRecord | None = None
    reply_formats: dict[str, str] = Field(default_factory=dict)
    camera: CameraRecord | None = None
    layout: SceneRecord | None = None

    def trajectory_array(self) -> np.ndarray:
        """(N, 3) camera path [m], base frame."""
        return np.asarray(self.trajectory, dtype=float).reshape(-1, 3)


def without_timing(record: Any) -> Any:
    """A record (model, or dict/list tree) as a tree without its wall-clock fields and source revision:
    what two runs with the same seed must agree on (a commit landing between them changes only
    ``git_revision``)."""
    if isinstance(record, BaseModel):
        record = record.model_dump(mode="json")
    if isinstance(record, dict):
        return {k: without_timing(v) for k, v in record.items() if k not in (*TIMING_FIELDS, "git_revision")}
    if isinstance(record, list):
        return [without_timing(v) for v in record]
    return record


def git_revision() -> str | None:
    """The source tree's git revision, when apvlm runs from a checkout."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def _step_record(step: Step, out: Path) -> StepRecord:
    view_png, overlay_png = step.png_files()
    view = f"step_{step.index:02d}_view.png"
    write_atomic(out / view, view_png)
    overlay = None
    if overlay_png is not None:
        overlay = f"step_{step.index:02d}_overlay.png"
        write_atomic(out / overlay, overlay_png)
    a, action = step.analysis, step.action
    if action is not None:  # kept exact, as the agent computed them
        gx, gy, gz = (float(c) for c in action.grid_coords)
        px, py, pz = (float(c) for c in action.position_base)
    return StepRecord(
        index=step.index,
        camera=Pose.from_matrix(step.T_base_cam),
        view=view,
        overlay=overlay,
        overlay_source=step.overlay_source,
        analysis=None
        if a is None
        else AnalysisRecord(reasoning=a.reasoning, answerable=a.answerable, answer=a.answer, confidence=a.confidence),
        calls=tuple(step.calls),
        attempts=tuple(step.attempts),
        action=None
        if action is None
        else ActionRecord(
            description=action.describe(),
            vertex=action.vertex,
            grid_coords=(gx, gy, gz),
            position=(px, py, pz),
            rot_x_deg=action.rot_x_deg,
            rot_y_deg=action.rot_y_deg,
        ),
        motion=None
        if step.motion is None
        else MotionRecord(
            ok=step.motion.ok, reason=step.motion.reason, length=step.motion.length, duration=step.motion.duration
        ),
        outcome=step.outcome,
    )


def _space_and_formats(episode: Episode) -> tuple[ActionSpaceRecord | None, dict[str, str]]:
    """The action space's facts and the reply formats its prompts were given, built as the loop built them."""
    from apvlm.episode.loop import reply_models
    from apvlm.vlm.replies import AnalyzerReply
    from apvlm.vlm.schema import reply_format_text

    formats = {"analyzer": reply_format_text(AnalyzerReply)}
    space = episode.space
    if space is None:  # a baseline: its own prompts' formats are not recorded
        return None, formats
    if space.moves and episode.grid is not None:
        policy, one_call = reply_models(space, episode.grid, labels=episode.config.labels)
        formats.update(policy=reply_format_text(policy), one_call=reply_format_text(one_call))
    facts = ActionSpaceRecord(
        name=space.name,
        grid=space.grid,
        target=space.target,
        rotations=tuple(space.rotations),
        labels=space.labels,
        home_image=space.home_image,
        rotation_deg=space.rotation_deg,
        plane_camera_height=space.plane_camera_height,
        min_camera_height=space.min_camera_height,
    )
    return facts, formats


def _camera(episode: Episode) -> CameraRecord | None:
    if not episode.steps:
        return None
    k = episode.steps[0].observation.intrinsics
    return CameraRecord(
        width=k.width, height=k.height, fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy, dist=tuple(float(c) for c in k.dist)
    )


def _reference_record(episode: Episode, run: RunIdentity) -> ReferenceRecord | None:
    """What the episode's PE / OE / OSR were measured against (the goal view when nothing was derived)."""
    r = episode.reference
    if r is None:
        return None if run.goal is None else ReferenceRecord(kind="goal", pose=run.goal)
    return ReferenceRecord(
        kind="best-view",
        pose=Pose.from_matrix(r.T_base_cam),
        action=r.action,
        target_pixels=r.target_pixels,
        identifiable=r.identifiable,
        candidates=r.candidates,
        coarse_renders=r.coarse_renders,
        full_renders=r.full_renders,
        checks=r.checks,
        wall_time_s=round(r.seconds, 3),
    )


def episode_record(
    episode: Episode, *, steps: tuple[StepRecord, ...], run: RunIdentity, world: Any = None
) -> EpisodeRecord:
    """The record of a finished episode (its step records already made, images written)."""
    space, formats = _space_and_formats(episode)
    c = episode.config
    return EpisodeRecord(
        apvlm_version=__version__,
        git_revision=git_revision(),
        **run.model_dump(),
        action_space=episode.method,
        mode=c.mode,
        config=RunConfigRecord(**{k: v for k, v in dataclasses.asdict(c).items() if k != "mode"}),
        query=episode.query,
        success=episode.success,
        answer=episode.answer,
        confidence=episode.confidence,
        best_guess=episode.best_guess,
        termination=episode.termination,
        metrics=Metrics(**episode.metrics),
        reference=_reference_record(episode, run),
        trajectory=tuple(vec3(p) for p in episode.trajectory),
        steps=steps,
        space=space,
        grid=GridRecord.from_grid(episode.grid) if episode.grid is not None else None,
        reply_formats=formats,
        camera=_camera(episode),
        layout=scene_record(world) if world is not None else None,
    )


def check_episode_folder(out: str | Path, *, overwrite: bool = False, owned: bool = False) -> Path:
    """Make sure an episode can be written to ``out``: checked before the world and any paid call.

    A new or empty folder is fine; one that holds an episode (``episode.json`` or ``calls.jsonl``)
    is replaced only with ``overwrite``, and one that holds other files never, unless the folder
    is ``owned``: apvlm's own (a sweep's job folder), whose content is replaced whatever it is.

    Returns:
        ``out`` made absolute, symbolic links resolved (the folder the episode is renamed to).

    Raises:
        ConfigError: One line naming the folder: it is a file, holds an episode and ``overwrite``
            was not given, holds other files (and is not ``owned``), or its parent cannot be
            written into.
    """
    out = Path(out).resolve()
    what = "the episode folder (--out)"
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{what} {out} is a file, not a folder")
    if not owned and out.is_dir() and any(out.iterdir()):
        if not ((out / EPISODE_FILE).exists() or (out / CALL_LOG_NAME).exists()):
            raise ConfigError(f"{what} {out} holds files but no episode; choose a new or empty folder")
        if not overwrite:
            raise ConfigError(
                f"{what} {out} already holds an episode; pass --overwrite to replace it "
                "(once the new one is complete), or choose another folder"
            )
    check_writable_folder(out.parent, what=f"{what} {out}: its parent folder")  # the new episode is staged there
    return out


def write_episode(
    episode: Episode, out: Path, *, run: RunIdentity, world: Any = None, overwrite: bool = False, owned: bool = False
) -> EpisodeRecord:
    """Write the episode folder (``episode.json``, ``calls.jsonl``, the images); returns the record written.

    The files are written into a hidden sibling folder which is renamed to ``out`` once every
    one is written (:mod:`apvlm.core.folders`): ``out`` holds the whole episode or is as it was.

    Args:
        episode: The finished episode.
        out: The folder (its parents are created if needed).
        run: Who ran it, on what (:class:`RunIdentity`).
        world: The world the episode ran in, for the table's markers and objects (see
            :func:`apvlm.records.scene.scene_record`); without it the record has no layout.
        overwrite: Replace an episode already in ``out`` (see :func:`check_episode_folder`).
        owned: ``out`` is apvlm's own (a sweep's job folder): replace whatever it holds.

    Raises:
        ConfigError: ``out`` cannot take the episode (:func:`check_episode_folder`).
        RecordError: A file could not be written (a full disk, ...): one line naming it;
            nothing was left in ``out`` or beside it.
    """
    out = check_episode_folder(out, overwrite=overwrite, owned=owned)
    staging = staging_folder(out)
    try:
        log = CallLog(staging / CALL_LOG_NAME)
        for step in episode.steps:
            for call in step.calls:
                log.append(call)
        steps = tuple(_step_record(s, staging) for s in episode.steps)
        record = episode_record(episode, steps=steps, run=run, world=world)
        write_atomic(staging / EPISODE_FILE, record.model_dump_json(indent=2) + "\n")
        publish_folder(staging, out, replace=overwrite or owned)
    except FileExistsError:  # another writer put an episode there while this one ran
        shutil.rmtree(staging, ignore_errors=True)
        check_episode_folder(out, overwrite=overwrite)
        raise
    except OSError as error:
        shutil.rmtree(staging, ignore_errors=True)
        name = Path(error.filename).name if error.filename else "a file"
        raise RecordError(
            f"cannot write the episode folder {out}: {name}: {error.strerror or error}; nothing was written there"
        ) from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return record


def read_episode(folder: str | Path) -> EpisodeRecord:
    """The record of an episode folder (``folder/episode.json``).

    Raises:
        RecordVersionError: The record was written in another schema version.
        RecordError: There is no readable ``episode.json``, or a field is missing or invalid.
    """
    file = Path(folder) / EPISODE_FILE
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RecordError(f"{file} does not exist; pass an episode folder written by `apvlm run --out`") from None
    except (OSError, ValueError) as exc:
        raise RecordError(f"cannot read {file}: {exc}") from None
    return validate_record(EpisodeRecord, data, source=str(file))

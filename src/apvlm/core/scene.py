"""Scene files: the table-top scenes an episode runs on (TOML, validated).

A scene names the query and its kind (what it asks, and so how :meth:`Scene.accepts` grades a
reply, :mod:`apvlm.core.grading`), the accepted answers, the objects on the table and a goal
view: the other reference of the PE / OE / OSR metrics (``--reference goal``; by default they
are measured against the trial's derived reference view, :mod:`apvlm.episode.reference`).
``docs/scene-format.md`` documents every field (a test holds it to this module); this module
reads and checks it. Bad files fail with
:class:`~apvlm.core.errors.SceneError` naming the field and the reason.

Orientation conventions of the file: ``euler_deg`` are extrinsic xyz angles in degrees about
the base axes. For an object, the identity is the object standing upright with its opening
(for containers) facing up. For the ``[goal]`` view, the identity is an OpenCV camera frame
aligned with the base frame (looking along base +z), so a camera looking straight down is
``euler_deg = [180, 0, 0]``; tilting it by 35 degrees towards the robot (the paper's x rotation)
is ``[145, 0, 0]``.

Jitter: with a trial seed, each object group (a top-level object and what is inside it) is
shifted by a uniformly random offset of at most ``pos_m`` in the table plane and turned by at
most ``yaw_deg`` about the vertical through it; the goal view's position moves with the
target's group, its orientation stays as the file gives it (a yawed view is one no action of the
paper's spaces can take, so it would put an error into OE that no agent could remove).
"""

from __future__ import annotations

import tomllib
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Literal, get_args

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    FiniteFloat,
    NonNegativeInt,
    ValidationError,
    field_validator,
    model_validator,
)

from apvlm.core import grading
from apvlm.core.bench_sets import bench_scene_file
from apvlm.core.catalogue import CATALOGUE
from apvlm.core.errors import SceneError
from apvlm.core.scene_rules import SIZE_RANGE_M, layout_problem
from apvlm.core.text import not_utf8

__all__ = [
    "CONTAINER_KINDS",
    "GEOMETRIC_KINDS",
    "OBJECT_KINDS",
    "QUERY_KINDS",
    "TABLE_SURFACES",
    "TIERS",
    "Goal",
    "Jitter",
    "SceneObject",
    "Scene",
    "default_answers",
    "load_scene",
    "packaged_scenes",
    "scene_file",
]

ContainerKind = Literal["mug", "cup", "tin", "bowl"]
ContentKind = Literal["ball", "strawberry", "lego", "cube"]
DistractorKind = Literal["box", "cylinder"]
GEOMETRIC_KINDS: tuple[str, ...] = (*get_args(ContainerKind), *get_args(ContentKind), *get_args(DistractorKind))
"""The kinds built from plain primitives, in one flat colour each (the paper scenes' kinds)."""
OBJECT_KINDS: tuple[str, ...] = (*GEOMETRIC_KINDS, *CATALOGUE)
"""Every kind a scene file may name: the geometric ones, then the catalogue's (:mod:`apvlm.core.catalogue`)."""
CONTAINER_KINDS: tuple[str, ...] = (
    *get_args(ContainerKind),
    *(k.name for k in CATALOGUE.values() if k.role == "container"),
)
TableSurface = Literal["plain", "wood", "cloth"]
TABLE_SURFACES: tuple[str, ...] = get_args(TableSurface)
"""The table tops a scene may stand on: one flat colour (the paper scenes'), wood grain, or a woven cloth."""
QueryKind = Literal["identity", "count", "colour", "which"]
QUERY_KINDS: tuple[str, ...] = get_args(QueryKind)
"""What a query asks (:mod:`apvlm.core.grading` grades each): what the target is, how many of its
kind its container holds, its colour, or which container holds it."""
Tier = Literal["easy", "medium", "hard"]
TIERS: tuple[str, ...] = get_args(Tier)
"""The difficulty tiers of generated scenes."""

# Size keys each kind takes, with defaults [m].
SIZE_DEFAULTS: dict[str, dict[str, float]] = {
    "mug": {"radius": 0.04, "height": 0.10, "wall": 0.005},
    "cup": {"radius": 0.04, "height": 0.11, "wall": 0.004},
    "tin": {"radius": 0.04, "height": 0.12, "wall": 0.002},
    "bowl": {"radius": 0.07, "height": 0.06, "wall": 0.005},
    "ball": {"radius": 0.0214},
    "strawberry": {"radius": 0.016},
    "lego": {"x": 0.032, "y": 0.016, "z": 0.0115},
    "cube": {"edge": 0.025},
    "box": {"x": 0.08, "y": 0.05, "z": 0.05},
    "cylinder": {"radius": 0.03, "height": 0.10},
    **{k.name: k.size for k in CATALOGUE.values()},
}

_Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SceneObject(_Strict):
    """One object on the table (docs/scene-format.md describes the fields)."""

    name: str = Field(min_length=1)
    kind: str
    pos: _Vec3 = (0.0, 0.0, 0.0)
    euler_deg: _Vec3 = (0.0, 0.0, 0.0)
    size: dict[str, FiniteFloat] = Field(default_factory=dict)
    rgba: tuple[float, float, float, float] | None = None
    colour: str | None = None
    inside: str | None = None
    target: bool = False

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, value):
        if value not in SIZE_DEFAULTS:
            raise ValueError(
                f"unknown kind {value!r}; the geometric kinds are {list(GEOMETRIC_KINDS)}, "
                f"the catalogue's {list(CATALOGUE)}"
            )
        return value

    @field_validator("rgba")
    @classmethod
    def _rgba_range(cls, value):
        if value is not None and not all(0.0 <= c <= 1.0 for c in value):
            raise ValueError("each component must lie in [0, 1]")
        return value

    @model_validator(mode="after")
    def _size_keys(self):
        if self.colour is not None:
            entry = CATALOGUE.get(self.kind)
            if entry is None:
                raise ValueError(f"colour: a {self.kind} has no named colours (give rgba); catalogue kinds have")
            if self.rgba is not None:
                raise ValueError("colour: give colour or rgba, not both")
            entry.colour(self.colour)
        allowed = SIZE_DEFAULTS[self.kind]
        unknown = sorted(set(self.size) - set(allowed))
        if unknown:
            raise ValueError(f"size: unknown key(s) {unknown} for kind {self.kind!r}; allowed: {sorted(allowed)}")
        lo, hi = SIZE_RANGE_M
        bad = sorted(k for k, v in self.size.items() if not lo <= v <= hi)
        if bad:
            raise ValueError(f"size: {bad} must be positive numbers from {lo:g} to {hi:g} m")
        return self

    def dims(self) -> dict[str, float]:
        """Size with the kind's defaults filled in [m]."""
        return {**SIZE_DEFAULTS[self.kind], **self.size}

    def base_rgba(self) -> tuple[float, float, float, float] | None:
        """The colour the file asks for: its ``rgba``, or its named ``colour``'s, or the catalogue
        kind's default colour; None leaves a geometric kind its own colour."""
        entry = CATALOGUE.get(self.kind)
        if self.rgba is not None or entry is None:
            return self.rgba
        return entry.colour(self.colour).rgba


class Goal(_Strict):
    """The ideal view: camera position [m] and orientation (OpenCV axes, extrinsic xyz [deg])."""

    pos: _Vec3
    euler_deg: _Vec3 = (180.0, 0.0, 0.0)


class Jitter(_Strict):
    """Per-trial randomisation amplitudes."""

    pos_m: FiniteFloat = Field(default=0.02, ge=0.0, le=0.2)
    yaw_deg: FiniteFloat = Field(default=15.0, ge=0.0, le=180.0)


class Scene(_Strict):
    """A validated scene."""

    name: str = Field(min_length=1)
    query: str = Field(min_length=1)
    query_kind: QueryKind = "identity"
    answers: tuple[str, ...] = ()
    description: str = ""
    table: TableSurface = "plain"
    tier: Tier | None = None
    difficulty: dict[str, NonNegativeInt] = Field(default_factory=dict)
    objects: tuple[SceneObject, ...] = Field(min_length=1)
    goal: Goal | None = None
    jitter: Jitter = Jitter()

    @model_validator(mode="before")
    @classmethod
    def _default_answers(cls, data):
        """A file without ``answers`` takes its query kind's defaults (:func:`default_answers`)."""
        if not isinstance(data, dict) or "answers" in data:
            return data
        try:
            objects = tuple(SceneObject.model_validate(o) for o in data.get("objects", ()))
        except (ValidationError, TypeError):  # the objects' own validation names what is wrong
            return data
        answers = default_answers(data.get("query_kind", "identity"), objects)
        return {**data, "answers": answers} if answers else data

    @model_validator(mode="after")
    def _references(self):
        names = [o.name for o in self.objects]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"objects: duplicate name(s) {dupes}")
        by_name = {o.name: o for o in self.objects}
        for i, obj in enumerate(self.objects):
            if obj.inside is None:
                if "pos" not in obj.model_fields_set:  # else the default (0, 0, 0) would be "0 m from the base"
                    raise ValueError(
                        f"objects[{i}].pos: missing; an object on the table needs pos = [x, y, z], "
                        "or inside = the name of its container"
                    )
                continue
            host = by_name.get(obj.inside)
            if host is None:
                raise ValueError(f"objects[{i}].inside: no object named {obj.inside!r}")
            if host.kind not in CONTAINER_KINDS:
                raise ValueError(
                    f"objects[{i}].inside: {obj.inside!r} is a {host.kind}, not a container {list(CONTAINER_KINDS)}"
                )
            if host.inside is not None:
                raise ValueError(f"objects[{i}].inside: {obj.inside!r} is itself inside another object")
            if obj.kind in CONTAINER_KINDS:
                raise ValueError(f"objects[{i}].inside: containers cannot be placed inside containers")
        targets = [o.name for o in self.objects if o.target]
        if len(targets) != 1:
            raise ValueError(f"objects: exactly one object must have target = true (found {len(targets)})")
        problem = self._query_problem()
        if problem:
            raise ValueError(problem)
        problem = layout_problem(self)
        if problem:
            raise ValueError(problem)
        asked = [o.name for o in self.objects if o.kind in CONTAINER_KINDS and _names(self.query, o)]
        target = self.target
        if asked and target.inside not in asked:
            where = f"inside {target.inside!r}" if target.inside else "in no container"
            raise ValueError(
                f"objects[{names.index(target.name)}].inside: the query asks about {asked[0]!r}, "
                f"but the target {target.name!r} is {where}"
            )
        return self

    def _query_problem(self) -> str | None:
        """How the objects or the answers do not fit the query kind, naming the field; None when they do."""
        target, kind = self.target, self.query_kind
        if kind in ("count", "which") and target.inside is None:
            return f"query_kind: a {kind} query's target must be inside a container; {target.name!r} is in none"
        if kind == "which":
            containers = [o.name for o in self.objects if o.kind in CONTAINER_KINDS]
            if len(containers) < 2:
                return f"query_kind: a which query needs at least two containers (found {containers})"
            holder, others = self.holder_and_others()
            if not grading.telling_answers(holder, others):
                return (
                    f"query_kind: {holder.name!r} holds the target but is called what another container is, "
                    "by kind and colour; a which query's containers must differ in kind or colour"
                )
        if not self.answers:
            if kind == "colour":
                return (
                    "answers: missing; a colour query's target of a geometric kind, or with rgba, "
                    "must list the colours accepted"
                )
            return "answers: missing; list the accepted answers (a target of a catalogue kind has them by default)"
        for i, answer in enumerate(self.answers):
            if kind == "count" and not grading.grade_count(answer, len(self.target_group), _kind_names(target)):
                return (
                    f"answers[{i}]: {answer!r} does not give {len(self.target_group)}, the number of "
                    f"{target.kind} objects inside {target.inside!r}"
                )
            if kind == "colour" and grading.colour_named(answer) is None:
                return f"answers[{i}]: {answer!r} names no colour ({sorted(set(grading.COLOUR_WORDS.values()))})"
            if kind == "which" and not self.accepts(answer):
                return f"answers[{i}]: {answer!r} does not tell {target.inside!r} apart from the other containers"
        return None

    @property
    def target(self) -> SceneObject:
        """The object the query is about (for a count query, one of :attr:`target_group`)."""
        return next(o for o in self.objects if o.target)

    @property
    def target_group(self) -> tuple[str, ...]:
        """The names of the objects the query is about, in file order: for a count query, the
        objects of the target's kind inside its container (the target among them); else the target."""
        return _counted(self.objects) if self.query_kind == "count" else (self.target.name,)

    def holder_and_others(self) -> tuple[grading.Container, list[grading.Container]]:
        """The container holding the target and the scene's other containers, as a reply names
        them (:class:`~apvlm.core.grading.Container`); for a which query, whose target is inside one."""
        containers = {o.name: _container(o) for o in self.objects if o.kind in CONTAINER_KINDS}
        holder = containers.pop(str(self.target.inside))
        return holder, list(containers.values())

    def accepts(self, answer: str) -> bool:
        """Whether ``answer`` is right, by the grader of the scene's ``query_kind`` (:mod:`apvlm.core.grading`).

        identity: an accepted answer's words appear in it in a row, not negated; count: the
        number it gives is the target group's size; colour: the first colour it names is an
        accepted one; which: it tells the target's container apart from the others.
        """
        if self.query_kind == "count":
            return grading.grade_count(answer, len(self.target_group), _kind_names(self.target))
        if self.query_kind == "colour":
            return grading.grade_colour(answer, self.answers)
        if self.query_kind == "which":
            holder, others = self.holder_and_others()
            return grading.grade_which(answer, holder, others)
        return grading.names_answer(answer, self.answers)

    def object(self, name: str) -> SceneObject:
        """The object called ``name``; :class:`SceneError` naming the scene's objects otherwise."""
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise SceneError(f"scene {self.name!r} has no object {name!r} (objects: {[o.name for o in self.objects]})")


def _counted(objects: Sequence[SceneObject]) -> tuple[str, ...]:
    """The names of the objects of the target's kind inside the target's container, in file order."""
    target = next(o for o in objects if o.target)
    return tuple(o.name for o in objects if o.kind == target.kind and o.inside == target.inside)


def _kind_names(obj: SceneObject) -> tuple[str, ...]:
    """What ``obj``'s kind is called: a catalogue kind's answers, or the geometric kind's name."""
    entry = CATALOGUE.get(obj.kind)
    return entry.answers if entry is not None else (obj.kind,)


def _container(obj: SceneObject) -> grading.Container:
    """``obj`` as a reply may name it: by name, by what its kind is called, by its colour's name."""
    entry = CATALOGUE.get(obj.kind)
    colour = entry.colour(obj.colour).name if entry is not None and obj.rgba is None else None
    return grading.Container(obj.name, _kind_names(obj), colour)


def default_answers(query_kind: str, objects: Sequence[SceneObject]) -> tuple[str, ...]:
    """The answers a scene of ``objects`` takes when its file gives none; () when there are none.

    identity: a catalogue target's answers; count: the number of objects of the target's kind
    inside its container; colour: a catalogue target's colour and the words a person would also
    use for it (:attr:`~apvlm.core.catalogue.Colour.also`; not when it has ``rgba``); which:
    the container holding the target by its kinds' names if they tell it apart, else by its
    colour and kind (``"red plastic cup"``).
    """
    targets = [o for o in objects if o.target]
    if len(targets) != 1:
        return ()
    target = targets[0]
    entry = CATALOGUE.get(target.kind)
    if query_kind == "identity":
        return entry.answers if entry is not None else ()
    if query_kind == "colour":
        if entry is None or target.rgba is not None:
            return ()
        colour = entry.colour(target.colour)
        return (colour.name, *colour.also)
    if target.inside is None:
        return ()
    if query_kind == "count":
        return (str(len(_counted(objects))),)
    containers = [_container(o) for o in objects if o.kind in CONTAINER_KINDS]
    holders = [c for c in containers if c.name == target.inside]
    if query_kind != "which" or len(holders) != 1:
        return ()
    return tuple(grading.telling_answers(holders[0], [c for c in containers if c is not holders[0]]))


def _names(text: str, obj: SceneObject) -> bool:
    """Whether ``text`` names ``obj``, by its name, its kind or (a catalogue kind) what a person
    calls it, as whole words."""
    entry = CATALOGUE.get(obj.kind)
    return grading.mentions(text, (obj.name, obj.kind, *(entry.answers if entry else ())))


def _format_error(source: str, error: ValidationError) -> str:
    first = error.errors()[0]
    loc = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in first["loc"]).replace(".[", "[")
    msg = first["msg"].removeprefix("Value error, ")
    where = f"{loc}: " if loc else ""
    more = f" (and {error.error_count() - 1} more)" if error.error_count() > 1 else ""
    return f"scene {source}: {where}{msg}{more}"


def scene_from_dict(data: dict, *, source: str = "<dict>") -> Scene:
    """Validate a parsed scene table."""
    try:
        return Scene.model_validate(data)
    except ValidationError as error:
        raise SceneError(_format_error(source, error)) from None


def packaged_scenes() -> dict[str, Path]:
    """Packaged scene names -> their files."""
    folder = resources.files("apvlm") / "scenes"
    return {Path(str(p)).stem: Path(str(p)) for p in sorted(folder.iterdir(), key=str) if str(p).endswith(".toml")}


def scene_file(name_or_path: str | Path) -> Path:
    """The file a scene name stands for: a packaged scene's, a benchmark scene's (``SET/SCENE``,
    its digest checked against its set's manifest: :mod:`apvlm.core.bench_sets`), or else the
    path itself (``~`` expanded; it may not exist).

    Raises:
        SceneError: A benchmark scene that its set does not list, or whose file differs from
            its digest.
    """
    text = str(name_or_path)
    packaged = packaged_scenes()
    if text in packaged:
        return packaged[text]
    return bench_scene_file(text) or Path(text).expanduser()


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a packaged scene or a benchmark set's scene by name, or a scene file by path.

    Raises:
        SceneError: Unknown name, a benchmark scene refused by its set's manifest, unreadable
            file, bad TOML, or a field that fails validation.
    """
    text = str(name_or_path)
    path = scene_file(text)
    if not path.is_file():
        raise SceneError(
            f"scene {text!r} is neither a packaged scene ({', '.join(packaged_scenes())}), "
            "a benchmark scene (SET/SCENE) nor an existing file"
        )
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as error:
        raise SceneError(f"scene {path}: {not_utf8(error)}") from None
    except tomllib.TOMLDecodeError as error:
        raise SceneError(f"scene {path}: invalid TOML: {error}") from None
    except OSError as error:
        raise SceneError(f"scene {path}: cannot read: {error.strerror}") from None
    return scene_from_dict(data, source=str(path))
